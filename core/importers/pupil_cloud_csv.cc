// Pupil Cloud "Timeseries Data (+ Scene Video)" exports and Neon Player CSV exports of Neon
// and Pupil Invisible recordings (docs: pupil-labs/pupil-docs, neon/data-collection/data-format):
//   gaze.csv               timestamp [ns], gaze x [px], gaze y [px], worn, fixation id, blink id, ...
//   world_timestamps.csv   timestamp [ns] of every scene video frame
//   scene_camera.json      camera_matrix (3x3), dist_coefs (k1 k2 p1 p2 k3 k4 k5 k6)
//   3d_eye_states.csv      pupil diameters, eye ball centres, optical axes (optional)
//   imu.csv, blinks.csv, fixations.csv, saccades.csv, events.csv      (optional)
//   info.json, <section>.mp4                                            (optional)

#include <cmath>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/capture/video_probe.h"
#include "core/importers/importer.h"
#include "core/importers/importer_util.h"
#include "core/util/delimited_text.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

// Neon's scene camera; Pupil Invisible exports carry their video (1088x1080) for the size.
constexpr int kDefaultWidth = 1600;
constexpr int kDefaultHeight = 1200;

// ------------------------------------------------------------------ helpers
absl::StatusOr<std::vector<int64_t>> ReadTimestampColumn(const DelimitedTable& table, std::string_view column,
                                                         bool strictly_increasing) {
  A3D_ASSIGN_OR_RETURN(int index, table.RequireColumn(column));
  std::vector<int64_t> times;
  times.reserve(table.rows().size());
  for (const DelimitedTable::Row& row : table.rows()) {
    A3D_ASSIGN_OR_RETURN(int64_t t, table.GetInt(row, index));
    if (!times.empty() && (t < times.back() || (strictly_increasing && t == times.back()))) {
      return absl::InvalidArgumentError(absl::StrCat(table.Where(row), ": column '", ToAbsl(column), "': ", t,
                                                     " is not after the previous ", times.back()));
    }
    times.push_back(t);
  }
  return times;
}

absl::StatusOr<std::optional<DelimitedTable>> ReadOptionalCsv(const fs::path& path) {
  if (!fs::exists(path)) return std::optional<DelimitedTable>();
  A3D_ASSIGN_OR_RETURN(DelimitedTable table, DelimitedTable::Read(path, {.delimiter = ','}));
  return std::optional<DelimitedTable>(std::move(table));
}

// ------------------------------------------------------------------ scene camera
absl::StatusOr<Camera> ReadSceneCameraJson(const fs::path& path, int width, int height) {
  A3D_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path));
  const json j = json::parse(text, nullptr, false);
  if (!j.is_object()) return absl::InvalidArgumentError(absl::StrCat(path.string(), ": not a JSON object"));
  try {
    const auto matrix = j.at("camera_matrix").get<std::vector<std::vector<double>>>();
    if (matrix.size() != 3 || matrix[0].size() != 3 || matrix[1].size() != 3) {
      return absl::InvalidArgumentError(absl::StrCat(path.string(), ": key 'camera_matrix' must be 3x3"));
    }
    // Older exports name the coefficients "distortion_coefficients"; both nest one list.
    const json& coefs = j.contains("dist_coefs") ? j["dist_coefs"] : j.at("distortion_coefficients");
    std::vector<double> distortion = coefs.is_array() && !coefs.empty() && coefs[0].is_array()
                                         ? coefs[0].get<std::vector<double>>()
                                         : coefs.get<std::vector<double>>();
    Camera camera = Camera::Pinhole(width, height, matrix[0][0], matrix[1][1], matrix[0][2], matrix[1][2]);
    camera.model = CameraModelType::kOpenCvRadTan;
    camera.distortion = std::move(distortion);
    A3D_RETURN_IF_ERROR(Annotate(camera.Validate(), path.string()));
    return camera;
  } catch (const json::exception& error) {
    return absl::InvalidArgumentError(absl::StrCat(path.string(), ": ", error.what()));
  }
}

std::optional<fs::path> FindVideo(const fs::path& dir) {
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() == ".mp4") return entry.path();
  }
  return std::nullopt;
}

// Frame timestamps, the video when present, the image size and the camera.
absl::StatusOr<importer_internal::SceneGeometry> ReadScene(const fs::path& dir, const ImportOptions& options,
                                                           Recording* recording) {
  A3D_ASSIGN_OR_RETURN(DelimitedTable frames, DelimitedTable::Read(dir / "world_timestamps.csv", {.delimiter = ','}));
  A3D_ASSIGN_OR_RETURN(recording->scene_video.frame_timestamps_ns,
                       ReadTimestampColumn(frames, "timestamp [ns]", /*strictly_increasing=*/true));
  const std::optional<fs::path> video = options.video_path ? options.video_path : FindVideo(dir);
  if (!video) recording->metadata["scene_size_source"] = "Neon default 1600x1200 (no video in the export)";
  std::optional<Camera> device_camera;
  if (fs::exists(dir / "scene_camera.json")) {
    // scene_camera.json has no size; the Neon size is right for it and AssignSceneCamera
    // rescales it when the exported video says otherwise.
    A3D_ASSIGN_OR_RETURN(device_camera,
                         ReadSceneCameraJson(dir / "scene_camera.json", kDefaultWidth, kDefaultHeight));
  }
  A3D_ASSIGN_OR_RETURN(importer_internal::SceneGeometry scene,
                       importer_internal::ResolveSceneGeometry(video, options, device_camera,
                                                               std::pair(kDefaultWidth, kDefaultHeight),
                                                               ToAbsl(dir.string())));
  importer_internal::AssignSceneCamera(options, device_camera, scene, recording);
  return scene;
}

// ------------------------------------------------------------------ gaze
struct GazeColumns {
  int timestamp, x, y;
  std::optional<int> worn;
};

absl::StatusOr<GazeColumns> FindGazeColumns(const DelimitedTable& table) {
  GazeColumns c;
  A3D_ASSIGN_OR_RETURN(c.timestamp, table.RequireColumn("timestamp [ns]"));
  A3D_ASSIGN_OR_RETURN(c.x, table.RequireColumn("gaze x [px]"));
  A3D_ASSIGN_OR_RETURN(c.y, table.RequireColumn("gaze y [px]"));
  c.worn = table.FindColumn("worn");
  return c;
}

absl::StatusOr<GazeSample> ReadGazeRow(const DelimitedTable& table, const DelimitedTable::Row& row,
                                       const GazeColumns& c) {
  GazeSample sample;
  A3D_ASSIGN_OR_RETURN(sample.timestamp_ns, table.GetInt(row, c.timestamp));
  double worn = 1.0;
  if (c.worn && !row.fields[*c.worn].empty()) {
    A3D_ASSIGN_OR_RETURN(worn, table.GetDouble(row, *c.worn));
  }
  sample.valid = worn > 0.5;
  if (!sample.valid) return sample;
  for (int axis = 0; axis < 2; ++axis) {
    const int column = axis == 0 ? c.x : c.y;
    A3D_ASSIGN_OR_RETURN(sample.gaze_px[axis], table.GetDouble(row, column));
    if (!std::isfinite(sample.gaze_px[axis])) {
      return absl::InvalidArgumentError(absl::StrCat(table.Where(row), ": column '", table.columns()[column],
                                                     "' is NaN in a sample marked worn"));
    }
  }
  return sample;
}

absl::StatusOr<std::vector<GazeSample>> ReadGaze(const fs::path& path) {
  A3D_ASSIGN_OR_RETURN(DelimitedTable table, DelimitedTable::Read(path, {.delimiter = ','}));
  A3D_ASSIGN_OR_RETURN(GazeColumns columns, FindGazeColumns(table));
  std::vector<GazeSample> gaze;
  gaze.reserve(table.rows().size());
  for (const DelimitedTable::Row& row : table.rows()) {
    A3D_ASSIGN_OR_RETURN(GazeSample sample, ReadGazeRow(table, row, columns));
    if (!gaze.empty() && sample.timestamp_ns < gaze.back().timestamp_ns) {
      return absl::InvalidArgumentError(absl::StrCat(table.Where(row), ": column 'timestamp [ns]': ",
                                                     sample.timestamp_ns, " is earlier than the previous ",
                                                     gaze.back().timestamp_ns));
    }
    gaze.push_back(sample);
  }
  return gaze;
}

// Per-eye data from 3d_eye_states.csv, joined to gaze by identical timestamps.
absl::StatusOr<std::optional<Eigen::Vector3d>> ReadVector(const DelimitedTable& table, const DelimitedTable::Row& row,
                                                          const std::string& prefix, const std::string& suffix) {
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) {
    const std::string name = prefix + " " + "xyz"[i] + suffix;
    const std::optional<int> column = table.FindColumn(name);
    if (!column || row.fields[*column].empty()) return std::optional<Eigen::Vector3d>();
    A3D_ASSIGN_OR_RETURN(v[i], table.GetDouble(row, *column));
  }
  return std::optional<Eigen::Vector3d>(v);
}

absl::StatusOr<EyeSample> ReadEye(const DelimitedTable& table, const DelimitedTable::Row& row, const std::string& side) {
  EyeSample eye;
  if (const auto pupil = table.FindColumn("pupil diameter " + side + " [mm]"); pupil && !row.fields[*pupil].empty()) {
    A3D_ASSIGN_OR_RETURN(eye.pupil_diameter_mm, table.GetDouble(row, *pupil));
  }
  A3D_ASSIGN_OR_RETURN(eye.gaze_origin_mm, ReadVector(table, row, "eye ball center " + side, " [mm]"));
  A3D_ASSIGN_OR_RETURN(std::optional<Eigen::Vector3d> axis, ReadVector(table, row, "optical axis " + side, ""));
  if (axis && axis->norm() > 0) eye.gaze_direction = axis->normalized();
  eye.valid = std::isfinite(eye.pupil_diameter_mm) || eye.gaze_direction.has_value();
  return eye;
}

absl::Status AttachEyeStates(const fs::path& path, std::vector<GazeSample>* gaze) {
  A3D_ASSIGN_OR_RETURN(std::optional<DelimitedTable> table, ReadOptionalCsv(path));
  if (!table) return absl::OkStatus();
  A3D_ASSIGN_OR_RETURN(std::vector<int64_t> times, ReadTimestampColumn(*table, "timestamp [ns]", false));
  size_t g = 0;
  for (size_t i = 0; i < times.size(); ++i) {
    while (g < gaze->size() && (*gaze)[g].timestamp_ns < times[i]) ++g;
    if (g == gaze->size()) break;
    if ((*gaze)[g].timestamp_ns != times[i]) continue;
    A3D_ASSIGN_OR_RETURN((*gaze)[g].left, ReadEye(*table, table->rows()[i], "left"));
    A3D_ASSIGN_OR_RETURN((*gaze)[g].right, ReadEye(*table, table->rows()[i], "right"));
  }
  return absl::OkStatus();
}

// ------------------------------------------------------------------ imu, events
absl::Status AddImu(const fs::path& path, Recording* recording) {
  A3D_ASSIGN_OR_RETURN(std::optional<DelimitedTable> table, ReadOptionalCsv(path));
  if (!table) return absl::OkStatus();
  const std::vector<std::pair<std::string, std::string>> kColumns = {
      {"gyro x [deg/s]", "gyro_x_deg_s"},  {"gyro y [deg/s]", "gyro_y_deg_s"},  {"gyro z [deg/s]", "gyro_z_deg_s"},
      {"acceleration x [g]", "accel_x_g"}, {"acceleration y [g]", "accel_y_g"}, {"acceleration z [g]", "accel_z_g"},
      {"quaternion w", "quat_w"},          {"quaternion x", "quat_x"},          {"quaternion y", "quat_y"},
      {"quaternion z", "quat_z"}};
  ExtraStream stream;
  stream.name = "imu";
  std::vector<int> indices;
  for (const auto& [source, column] : kColumns) {
    A3D_ASSIGN_OR_RETURN(int index, table->RequireColumn(source));
    indices.push_back(index);
    stream.columns.push_back(column);
  }
  A3D_ASSIGN_OR_RETURN(stream.timestamps_ns, ReadTimestampColumn(*table, "timestamp [ns]", false));
  for (const DelimitedTable::Row& row : table->rows()) {
    for (int index : indices) {
      A3D_ASSIGN_OR_RETURN(double value, table->GetDouble(row, index));
      stream.values.push_back(value);
    }
  }
  recording->streams.push_back(std::move(stream));
  return absl::OkStatus();
}

absl::Status AddIntervals(const fs::path& path, const std::string& kind, Recording* recording) {
  A3D_ASSIGN_OR_RETURN(std::optional<DelimitedTable> table, ReadOptionalCsv(path));
  if (!table) return absl::OkStatus();
  A3D_ASSIGN_OR_RETURN(int start, table->RequireColumn("start timestamp [ns]"));
  A3D_ASSIGN_OR_RETURN(int end, table->RequireColumn("end timestamp [ns]"));
  for (const DelimitedTable::Row& row : table->rows()) {
    RecordingEvent event{kind, 0, 0, ""};
    A3D_ASSIGN_OR_RETURN(event.start_ns, table->GetInt(row, start));
    A3D_ASSIGN_OR_RETURN(event.end_ns, table->GetInt(row, end));
    if (event.end_ns < event.start_ns) {
      return absl::InvalidArgumentError(absl::StrCat(table->Where(row), ": end timestamp is before start timestamp"));
    }
    recording->events.push_back(std::move(event));
  }
  return absl::OkStatus();
}

absl::Status AddMarkers(const fs::path& path, Recording* recording) {
  A3D_ASSIGN_OR_RETURN(std::optional<DelimitedTable> table, ReadOptionalCsv(path));
  if (!table) return absl::OkStatus();
  A3D_ASSIGN_OR_RETURN(int time, table->RequireColumn("timestamp [ns]"));
  A3D_ASSIGN_OR_RETURN(int name, table->RequireColumn("name"));
  for (const DelimitedTable::Row& row : table->rows()) {
    A3D_ASSIGN_OR_RETURN(int64_t t, table->GetInt(row, time));
    recording->events.push_back({"marker", t, t, row.fields[name]});
  }
  return absl::OkStatus();
}

void ReadInfo(const fs::path& path, Recording* recording) {
  recording->device = "Pupil Labs (Pupil Cloud export)";
  const absl::StatusOr<std::string> text = ReadFileToString(path);
  if (!text.ok()) return;  // info.json is optional in CSV exports
  const json info = json::parse(*text, nullptr, false);
  if (!info.is_object()) return;
  if (info.contains("module_serial_number") && info["module_serial_number"].is_string()) {
    recording->device = absl::StrCat("Pupil Labs Neon, module ", info["module_serial_number"].get<std::string>());
  }
  for (const char* key : {"recording_id", "wearer_id", "app_version", "data_format_version"}) {
    if (info.contains(key) && info[key].is_string()) recording->metadata[key] = info[key].get<std::string>();
  }
}

}  // namespace

absl::StatusOr<Recording> ImportPupilCloudCsv(const fs::path& dir, const ImportOptions& options) {
  if (!fs::is_directory(dir)) return absl::NotFoundError(absl::StrCat(dir.string(), ": not a directory"));
  Recording recording;
  recording.source_format = "pupil_cloud";
  ReadInfo(dir / "info.json", &recording);
  A3D_ASSIGN_OR_RETURN(const importer_internal::SceneGeometry scene, ReadScene(dir, options, &recording));
  A3D_ASSIGN_OR_RETURN(recording.gaze, ReadGaze(dir / "gaze.csv"));
  A3D_RETURN_IF_ERROR(AttachEyeStates(dir / "3d_eye_states.csv", &recording.gaze));
  A3D_RETURN_IF_ERROR(AddImu(dir / "imu.csv", &recording));
  A3D_RETURN_IF_ERROR(AddIntervals(dir / "blinks.csv", "blink", &recording));
  A3D_RETURN_IF_ERROR(AddIntervals(dir / "fixations.csv", "fixation", &recording));
  A3D_RETURN_IF_ERROR(AddIntervals(dir / "saccades.csv", "saccade", &recording));
  A3D_RETURN_IF_ERROR(AddMarkers(dir / "events.csv", &recording));
  return importer_internal::FinishRecording(scene, ToAbsl(dir.string()), std::move(recording));
}

}  // namespace a3d

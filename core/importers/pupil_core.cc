// Pupil Core exports written by Pupil Player's Raw Data Exporter:
//   <recording>/exports/<nnn>/gaze_positions.csv      gaze (columns from pupil-labs/pupil,
//                                                     raw_data_exporter.py)
//   <recording>/exports/<nnn>/world.mp4               world video export (optional)
//   <recording>/exports/<nnn>/world_timestamps.{csv,npy}   its frame times (optional)
//   <recording>/world.mp4, world_timestamps.npy       the recording's own video and times
//   <recording>/info.player.json                      recording metadata (optional)
// Timestamps are Pupil time in seconds; norm_pos has its origin at the bottom left.

#include <cstring>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "core/importers/importer.h"
#include "core/importers/importer_util.h"
#include "core/importers/json_records.h"
#include "core/util/delimited_text.h"
#include "core/util/file_io.h"
#include "core/util/logging.h"
#include "core/util/status.h"

namespace a3d {
namespace {

namespace fs = std::filesystem;
namespace ii = importer_internal;

// ---- world_timestamps.npy: NumPy's format, 1-D little-endian float64 only ----

absl::StatusOr<std::string> NpyHeaderValue(absl::string_view header, absl::string_view key,
                                           const fs::path& path) {
  const size_t at = header.find(absl::StrCat("'", key, "'"));
  const size_t colon = at == absl::string_view::npos ? at : header.find(':', at);
  if (colon == absl::string_view::npos) {
    return absl::InvalidArgumentError(
        absl::StrCat(path.string(), ": NPY header has no '", key, "': ", header));
  }
  const size_t begin = header.find_first_not_of(' ', colon + 1);
  const bool tuple = begin != absl::string_view::npos && header[begin] == '(';
  size_t end = begin == absl::string_view::npos ? begin
               : tuple                          ? header.find(')', begin)
                                                : header.find_first_of(",}", begin);
  if (end == absl::string_view::npos) {
    return absl::InvalidArgumentError(
        absl::StrCat(path.string(), ": NPY header value of '", key, "' is malformed: ", header));
  }
  if (tuple) ++end;
  return std::string(header.substr(begin, end - begin));
}

absl::StatusOr<std::vector<double>> ReadNpyFloat64Vector(const fs::path& path) {
  A3D_ASSIGN_OR_RETURN(const std::string bytes, ReadFileToString(path));
  if (bytes.size() < 10 || bytes.compare(0, 6, "\x93NUMPY") != 0) {
    return absl::InvalidArgumentError(absl::StrCat(path.string(), ": not a NumPy .npy file"));
  }
  const int major = static_cast<unsigned char>(bytes[6]);
  const size_t length_bytes = major == 1 ? 2 : 4;
  uint32_t header_length = 0;
  std::memcpy(&header_length, bytes.data() + 8, length_bytes);  // little endian
  const size_t data_offset = 8 + length_bytes + header_length;
  if (data_offset > bytes.size()) {
    return absl::DataLossError(absl::StrCat(path.string(), ": truncated NPY header"));
  }
  const absl::string_view header(bytes.data() + 8 + length_bytes, header_length);
  A3D_ASSIGN_OR_RETURN(const std::string descr, NpyHeaderValue(header, "descr", path));
  A3D_ASSIGN_OR_RETURN(const std::string shape, NpyHeaderValue(header, "shape", path));
  int64_t count = 0;
  const absl::string_view inner = absl::string_view(shape).substr(1, shape.size() - 2);
  const absl::string_view first = inner.substr(0, inner.find(','));
  if ((descr != "'<f8'" && descr != "'float64'") || !absl::SimpleAtoi(first, &count) ||
      inner.find_first_not_of(" ,", first.size()) != absl::string_view::npos) {
    return absl::InvalidArgumentError(absl::StrCat(
        path.string(), ": expected a 1-D '<f8' array, found descr ", descr, " shape ", shape));
  }
  if (bytes.size() - data_offset < static_cast<size_t>(count) * 8) {
    return absl::DataLossError(absl::StrCat(path.string(), ": truncated: the header announces ",
                                            count, " values, the file holds ",
                                            (bytes.size() - data_offset) / 8));
  }
  std::vector<double> values(static_cast<size_t>(count));
  std::memcpy(values.data(), bytes.data() + data_offset, values.size() * 8);
  return values;
}

absl::StatusOr<std::vector<double>> ReadWorldTimestampsCsv(const fs::path& path) {
  // Pupil writes it with numpy.savetxt: header "# timestamps [seconds],pts".
  A3D_ASSIGN_OR_RETURN(const DelimitedTable table, DelimitedTable::Read(path));
  A3D_ASSIGN_OR_RETURN(const int column,
                       table.RequireAnyColumn({"# timestamps [seconds]", "timestamps [seconds]",
                                               "# timestamps", "timestamp"}));
  std::vector<double> values;
  for (const auto& row : table.rows()) {
    A3D_ASSIGN_OR_RETURN(const double t_s, table.GetDouble(row, column));
    values.push_back(t_s);
  }
  return values;
}

// ---- Layout ----

struct PupilLayout {
  fs::path gaze_csv;
  fs::path scene_dir;  // where world.mp4 / world_timestamps.* are taken from
  std::optional<fs::path> recording_dir;
};

PupilLayout LocatePupil(const fs::path& path) {
  PupilLayout layout;
  layout.gaze_csv = fs::is_directory(path) ? path / "gaze_positions.csv" : path;
  const fs::path export_dir = fs::absolute(layout.gaze_csv).parent_path();
  if (export_dir.parent_path().filename() == "exports") {
    layout.recording_dir = export_dir.parent_path().parent_path();
  }
  layout.scene_dir = export_dir;
  const bool export_has_scene = fs::exists(export_dir / "world.mp4") ||
                                fs::exists(export_dir / "world_timestamps.npy") ||
                                fs::exists(export_dir / "world_timestamps.csv");
  if (!export_has_scene && layout.recording_dir) layout.scene_dir = *layout.recording_dir;
  return layout;
}

absl::StatusOr<std::optional<std::vector<double>>> ReadWorldTimestamps(const fs::path& dir) {
  if (fs::exists(dir / "world_timestamps.csv")) {
    return ReadWorldTimestampsCsv(dir / "world_timestamps.csv");
  }
  if (fs::exists(dir / "world_timestamps.npy")) {
    return ReadNpyFloat64Vector(dir / "world_timestamps.npy");
  }
  return std::optional<std::vector<double>>();
}

// ---- gaze_positions.csv ----

struct PupilColumns {
  int timestamp = 0, world_index = 0, confidence = 0, x = 0, y = 0;
  std::optional<int> point_3d[3];
  std::optional<int> eye_center[2][3];  // eye 0 = right eye, eye 1 = left (Pupil's ids)
  std::optional<int> gaze_normal[2][3];
};

absl::StatusOr<PupilColumns> FindPupilColumns(const DelimitedTable& table) {
  PupilColumns c;
  // "timestamp"/"index" are the names of Player exports before v1.8.
  A3D_ASSIGN_OR_RETURN(c.timestamp, table.RequireAnyColumn({"gaze_timestamp", "timestamp"}));
  A3D_ASSIGN_OR_RETURN(c.world_index, table.RequireAnyColumn({"world_index", "index"}));
  A3D_ASSIGN_OR_RETURN(c.confidence, table.RequireColumn("confidence"));
  A3D_ASSIGN_OR_RETURN(c.x, table.RequireColumn("norm_pos_x"));
  A3D_ASSIGN_OR_RETURN(c.y, table.RequireColumn("norm_pos_y"));
  const char* axes[] = {"x", "y", "z"};
  for (int a = 0; a < 3; ++a) {
    c.point_3d[a] = table.FindColumn(absl::StrCat("gaze_point_3d_", axes[a]));
    for (int eye = 0; eye < 2; ++eye) {
      c.eye_center[eye][a] = table.FindColumn(absl::StrCat("eye_center", eye, "_3d_", axes[a]));
      c.gaze_normal[eye][a] = table.FindColumn(absl::StrCat("gaze_normal", eye, "_", axes[a]));
    }
  }
  return c;
}

absl::StatusOr<Eigen::Vector3d> ReadOptionalVector3(const DelimitedTable& table,
                                                    const DelimitedTable::Row& row,
                                                    const std::optional<int> (&columns)[3]) {
  Eigen::Vector3d v;
  for (int a = 0; a < 3; ++a) {
    A3D_ASSIGN_OR_RETURN(v[a], ii::ReadOptionalDouble(table, row, columns[a]));
  }
  return v;
}

// The eye's 3D data when any of it is present; blank for 2D gaze mapping.
absl::StatusOr<std::optional<EyeSample>> ReadPupilEye(const DelimitedTable& table,
                                                      const DelimitedTable::Row& row,
                                                      const PupilColumns& c, int eye_id,
                                                      bool sample_valid) {
  A3D_ASSIGN_OR_RETURN(const Eigen::Vector3d center,
                       ReadOptionalVector3(table, row, c.eye_center[eye_id]));
  A3D_ASSIGN_OR_RETURN(const Eigen::Vector3d normal,
                       ReadOptionalVector3(table, row, c.gaze_normal[eye_id]));
  if (center.array().isNaN().all() && normal.array().isNaN().all()) {
    return std::optional<EyeSample>();
  }
  EyeSample eye;
  if (center.allFinite()) eye.gaze_origin_mm = center;
  if (normal.allFinite()) eye.gaze_direction = normal;
  eye.valid = sample_valid && eye.gaze_direction.has_value();
  return std::optional<EyeSample>(eye);
}

struct PupilGaze {
  std::vector<GazeSample> samples;
  ExtraStream gaze_point_3d = ii::GazePoint3dStream();
  std::map<int64_t, int64_t> first_timestamp_ns_by_frame;
};

absl::Status ReadPupilRow(const DelimitedTable& table, const DelimitedTable::Row& row,
                          const PupilColumns& c, const ii::SceneGeometry& scene,
                          const ImportOptions& options, ii::MonotonicCheck* check,
                          PupilGaze* gaze) {
  const std::string where = table.Where(row);
  A3D_ASSIGN_OR_RETURN(const double t_s, table.GetDouble(row, c.timestamp));
  GazeSample sample;
  A3D_ASSIGN_OR_RETURN(sample.timestamp_ns, ii::TimestampToNs(t_s, TimestampUnit::kSeconds, where,
                                                              table.columns()[c.timestamp]));
  A3D_RETURN_IF_ERROR(check->Check(t_s, where));
  A3D_ASSIGN_OR_RETURN(const int64_t world_index, table.GetInt(row, c.world_index));
  A3D_ASSIGN_OR_RETURN(const double confidence, table.GetDouble(row, c.confidence));
  A3D_ASSIGN_OR_RETURN(const double x, ii::ReadOptionalDouble(table, row, c.x));
  A3D_ASSIGN_OR_RETURN(const double y, ii::ReadOptionalDouble(table, row, c.y));
  sample.valid = confidence >= options.min_confidence;
  if (sample.valid) {
    A3D_RETURN_IF_ERROR(ii::CheckFinite({x}, where, "norm_pos_x"));
    A3D_RETURN_IF_ERROR(ii::CheckFinite({y}, where, "norm_pos_y"));
    sample.gaze_px =
        ii::NormalizedToPixel({x, y}, scene.width, scene.height, NormalizedYOrigin::kBottom);
    A3D_ASSIGN_OR_RETURN(const Eigen::Vector3d p, ReadOptionalVector3(table, row, c.point_3d));
    if (p.allFinite()) {
      ii::AppendStreamRow(sample.timestamp_ns, {p.x(), p.y(), p.z()}, &gaze->gaze_point_3d);
    }
  }
  A3D_ASSIGN_OR_RETURN(sample.right, ReadPupilEye(table, row, c, 0, sample.valid));
  A3D_ASSIGN_OR_RETURN(sample.left, ReadPupilEye(table, row, c, 1, sample.valid));
  gaze->first_timestamp_ns_by_frame.emplace(world_index, sample.timestamp_ns);
  gaze->samples.push_back(std::move(sample));
  return absl::OkStatus();
}

// ---- Scene frames and metadata ----

absl::StatusOr<std::vector<int64_t>> PupilFrameTimestamps(const PupilLayout& layout,
                                                          const ii::SceneGeometry& scene,
                                                          const PupilGaze& gaze) {
  A3D_ASSIGN_OR_RETURN(const std::optional<std::vector<double>> world_s,
                       ReadWorldTimestamps(layout.scene_dir));
  if (!world_s) {
    // No frame times: frame k starts at its first gaze sample (world_index = closest frame).
    if (!scene.video) return std::vector<int64_t>();
    return ii::FrameTimestampsFromReferences(gaze.first_timestamp_ns_by_frame,
                                             scene.video->frame_count, scene.video->fps,
                                             layout.gaze_csv.string());
  }
  if (scene.video &&
      std::abs(scene.video->frame_count - static_cast<int64_t>(world_s->size())) > 1) {
    A3D_LOG_WARN("{}: {} world timestamps for {} video frames", layout.scene_dir.string(),
                 world_s->size(), scene.video->frame_count);
  }
  std::vector<int64_t> timestamps_ns;
  timestamps_ns.reserve(world_s->size());
  for (double t_s : *world_s) {
    const std::string where = absl::StrCat((layout.scene_dir / "world_timestamps").string(),
                                           ": frame ", timestamps_ns.size());
    A3D_ASSIGN_OR_RETURN(const int64_t t_ns,
                         ii::TimestampToNs(t_s, TimestampUnit::kSeconds, where, "timestamp"));
    timestamps_ns.push_back(t_ns);
  }
  return timestamps_ns;
}

absl::Status ReadPupilMetadata(const PupilLayout& layout, Recording* recording) {
  recording->device = "Pupil Labs Pupil Core";
  if (!layout.recording_dir || !fs::exists(*layout.recording_dir / "info.player.json")) {
    return absl::OkStatus();
  }
  A3D_ASSIGN_OR_RETURN(const ii::Json info,
                       ii::ReadJsonFile(*layout.recording_dir / "info.player.json"));
  for (const char* key : {"recording_uuid", "recording_name", "recording_software_version",
                          "start_time_system_s", "start_time_synced_s"}) {
    if (std::string text = ii::ScalarText(ii::FindMember(info, key)); !text.empty()) {
      recording->metadata[key] = std::move(text);
    }
  }
  return absl::OkStatus();
}

std::optional<fs::path> FindPupilVideo(const PupilLayout& layout, const ImportOptions& options) {
  if (options.video_path) return options.video_path;
  if (fs::exists(layout.scene_dir / "world.mp4")) return layout.scene_dir / "world.mp4";
  return std::nullopt;
}

}  // namespace

absl::StatusOr<Recording> ImportPupilCoreExport(const std::filesystem::path& path,
                                                const ImportOptions& options) {
  const PupilLayout layout = LocatePupil(path);
  A3D_RETURN_IF_ERROR(CheckExists(layout.gaze_csv, "Pupil Player gaze export"));
  A3D_ASSIGN_OR_RETURN(const DelimitedTable table, DelimitedTable::Read(layout.gaze_csv));
  A3D_ASSIGN_OR_RETURN(const PupilColumns columns, FindPupilColumns(table));
  // Without a video or a camera the size is unknown: FailedPrecondition, no guessed size.
  A3D_ASSIGN_OR_RETURN(
      const ii::SceneGeometry scene,
      ii::ResolveSceneGeometry(FindPupilVideo(layout, options), options, std::nullopt, std::nullopt,
                               layout.gaze_csv.string()));
  PupilGaze gaze;
  ii::MonotonicCheck check(table.columns()[columns.timestamp]);
  for (const auto& row : table.rows()) {
    A3D_RETURN_IF_ERROR(ReadPupilRow(table, row, columns, scene, options, &check, &gaze));
  }
  Recording recording;
  recording.source_format = "pupil_core";
  A3D_RETURN_IF_ERROR(ReadPupilMetadata(layout, &recording));
  recording.metadata["min_confidence"] = ii::FormatNumber(options.min_confidence);
  A3D_ASSIGN_OR_RETURN(recording.scene_video.frame_timestamps_ns,
                       PupilFrameTimestamps(layout, scene, gaze));
  recording.gaze = std::move(gaze.samples);
  ii::AddStreamIfNotEmpty(std::move(gaze.gaze_point_3d), &recording);
  ii::AssignSceneCamera(options, std::nullopt, scene, &recording);
  return ii::FinishRecording(scene, path.string(), std::move(recording));
}

}  // namespace a3d

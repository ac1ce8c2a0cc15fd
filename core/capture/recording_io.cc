#include "core/capture/recording_io.h"

#include <cmath>
#include <random>
#include <string>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/util/delimited_text.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

constexpr const char* kMetadataFile = kRecordingMetadataFileName;
constexpr const char* kGazeFile = kGazeCsvFileName;
constexpr const char* kSceneTimestampsFile = kSceneTimestampsCsvFileName;
constexpr const char* kEventsFile = kEventsCsvFileName;

// ---------------------------------------------------------------- number formatting
std::string FormatNumber(double value) { return std::isfinite(value) ? fmt::format("{}", value) : "nan"; }
std::string FormatOptional(double value) { return std::isnan(value) ? "" : fmt::format("{}", value); }

// ---------------------------------------------------------------- camera <-> json
json CameraToJson(const Camera& camera) {
  return {{"model", std::string(CameraModelName(camera.model))},
          {"width", camera.width}, {"height", camera.height},
          {"fx", camera.fx}, {"fy", camera.fy}, {"cx", camera.cx}, {"cy", camera.cy},
          {"distortion", camera.distortion}};
}

absl::StatusOr<Camera> CameraFromJson(const json& j) {
  Camera camera;
  A3D_ASSIGN_OR_RETURN(camera.model, ParseCameraModelName(j.at("model").get<std::string>()));
  camera.width = j.at("width").get<int>();
  camera.height = j.at("height").get<int>();
  camera.fx = j.at("fx").get<double>();
  camera.fy = j.at("fy").get<double>();
  camera.cx = j.at("cx").get<double>();
  camera.cy = j.at("cy").get<double>();
  camera.distortion = j.value("distortion", std::vector<double>{});
  A3D_RETURN_IF_ERROR(camera.Validate());
  return camera;
}

// ---------------------------------------------------------------- gaze.csv
const char* const kEyeFields[] = {"valid",       "x_px",        "y_px",  "pupil_mm",
                                  "origin_x_mm", "origin_y_mm", "origin_z_mm",
                                  "dir_x",       "dir_y",       "dir_z"};
constexpr int kEyeFieldCount = 10;

void AppendEyeHeader(std::string_view eye, std::string* out) {
  for (const char* field : kEyeFields) absl::StrAppend(out, ",", ToAbsl(eye), "_", field);
}

void AppendEyeFields(const std::optional<EyeSample>& eye, std::string* out) {
  if (!eye) {
    out->append(kEyeFieldCount, ',');
    return;
  }
  auto vec = [&](const auto& v, int i) { return v ? FormatNumber((*v)[i]) : std::string(); };
  absl::StrAppend(out, ",", eye->valid ? 1 : 0, ",", vec(eye->gaze_px, 0), ",",
                  vec(eye->gaze_px, 1), ",", FormatOptional(eye->pupil_diameter_mm));
  for (int i = 0; i < 3; ++i) absl::StrAppend(out, ",", vec(eye->gaze_origin_mm, i));
  for (int i = 0; i < 3; ++i) absl::StrAppend(out, ",", vec(eye->gaze_direction, i));
}

std::string FormatGazeCsv(const std::vector<GazeSample>& gaze) {
  bool has_left = false, has_right = false;
  for (const GazeSample& s : gaze) {
    has_left |= s.left.has_value();
    has_right |= s.right.has_value();
  }
  std::string out = "timestamp_ns,x_px,y_px,valid";
  if (has_left) AppendEyeHeader("left", &out);
  if (has_right) AppendEyeHeader("right", &out);
  out += "\n";
  for (const GazeSample& s : gaze) {
    absl::StrAppend(&out, s.timestamp_ns, ",", s.valid ? FormatNumber(s.gaze_px.x()) : "", ",",
                    s.valid ? FormatNumber(s.gaze_px.y()) : "", ",", s.valid ? 1 : 0);
    if (has_left) AppendEyeFields(s.left, &out);
    if (has_right) AppendEyeFields(s.right, &out);
    out += "\n";
  }
  return out;
}

// Reads an optional number: empty field -> nullopt; garbage -> error naming line and column.
absl::StatusOr<std::optional<double>> OptionalDouble(const DelimitedTable& table,
                                                     const DelimitedTable::Row& row, int column) {
  if (row.fields[column].empty()) return std::optional<double>();
  A3D_ASSIGN_OR_RETURN(double value, table.GetDouble(row, column));
  return std::optional<double>(value);
}

absl::StatusOr<std::optional<Eigen::Vector3d>> OptionalVector3(const DelimitedTable& table,
                                                               const DelimitedTable::Row& row,
                                                               int first_column) {
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) {
    A3D_ASSIGN_OR_RETURN(std::optional<double> x, OptionalDouble(table, row, first_column + i));
    if (!x) return std::optional<Eigen::Vector3d>();
    v[i] = *x;
  }
  return std::optional<Eigen::Vector3d>(v);
}

absl::StatusOr<std::optional<EyeSample>> ReadEye(const DelimitedTable& table,
                                                 const DelimitedTable::Row& row, int first) {
  if (row.fields[first].empty()) return std::optional<EyeSample>();
  EyeSample eye;
  A3D_ASSIGN_OR_RETURN(int64_t valid, table.GetInt(row, first));
  eye.valid = valid != 0;
  A3D_ASSIGN_OR_RETURN(std::optional<double> x, OptionalDouble(table, row, first + 1));
  A3D_ASSIGN_OR_RETURN(std::optional<double> y, OptionalDouble(table, row, first + 2));
  if (x && y) eye.gaze_px = Eigen::Vector2d(*x, *y);
  A3D_ASSIGN_OR_RETURN(std::optional<double> pupil, OptionalDouble(table, row, first + 3));
  if (pupil) eye.pupil_diameter_mm = *pupil;
  A3D_ASSIGN_OR_RETURN(eye.gaze_origin_mm, OptionalVector3(table, row, first + 4));
  A3D_ASSIGN_OR_RETURN(eye.gaze_direction, OptionalVector3(table, row, first + 7));
  return std::optional<EyeSample>(eye);
}

absl::StatusOr<GazeSample> ReadGazeRow(const DelimitedTable& table, const DelimitedTable::Row& row,
                                       std::optional<int> left, std::optional<int> right) {
  GazeSample sample;
  A3D_ASSIGN_OR_RETURN(sample.timestamp_ns, table.GetInt(row, 0));
  A3D_ASSIGN_OR_RETURN(int64_t valid, table.GetInt(row, 3));
  sample.valid = valid != 0;
  if (sample.valid) {
    A3D_ASSIGN_OR_RETURN(sample.gaze_px.x(), table.GetDouble(row, 1));
    A3D_ASSIGN_OR_RETURN(sample.gaze_px.y(), table.GetDouble(row, 2));
    for (int axis = 0; axis < 2; ++axis) {
      if (!std::isfinite(sample.gaze_px[axis])) {
        return absl::InvalidArgumentError(absl::StrCat(table.Where(row), ": column '",
                                                       table.columns()[1 + axis],
                                                       "' is not finite in a valid sample"));
      }
    }
  }
  if (left) {
    A3D_ASSIGN_OR_RETURN(sample.left, ReadEye(table, row, *left));
  }
  if (right) {
    A3D_ASSIGN_OR_RETURN(sample.right, ReadEye(table, row, *right));
  }
  return sample;
}

absl::Status RequireColumnsInOrder(const DelimitedTable& table,
                                   const std::vector<std::string>& expected) {
  for (size_t i = 0; i < expected.size(); ++i) {
    if (i >= table.columns().size() || table.columns()[i] != expected[i]) {
      return absl::InvalidArgumentError(absl::StrCat(table.source_name(), ": column ", i + 1,
                                                     " must be '", expected[i], "'"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<GazeSample>> ReadGazeCsv(const fs::path& path) {
  A3D_ASSIGN_OR_RETURN(DelimitedTable table, DelimitedTable::Read(path, {.delimiter = ','}));
  A3D_RETURN_IF_ERROR(RequireColumnsInOrder(table, {"timestamp_ns", "x_px", "y_px", "valid"}));
  const std::optional<int> left = table.FindColumn("left_valid");
  const std::optional<int> right = table.FindColumn("right_valid");
  std::vector<GazeSample> gaze;
  gaze.reserve(table.rows().size());
  for (const DelimitedTable::Row& row : table.rows()) {
    A3D_ASSIGN_OR_RETURN(GazeSample sample, ReadGazeRow(table, row, left, right));
    if (!gaze.empty() && sample.timestamp_ns < gaze.back().timestamp_ns) {
      return absl::InvalidArgumentError(absl::StrCat(
          table.Where(row), ": column 'timestamp_ns': ", sample.timestamp_ns,
          " is earlier than the previous ", gaze.back().timestamp_ns));
    }
    gaze.push_back(std::move(sample));
  }
  return gaze;
}

// ---------------------------------------------------------------- timestamp lists, streams
absl::StatusOr<std::vector<int64_t>> ReadSceneTimestamps(const fs::path& path) {
  A3D_ASSIGN_OR_RETURN(DelimitedTable table, DelimitedTable::Read(path, {.delimiter = ','}));
  A3D_RETURN_IF_ERROR(RequireColumnsInOrder(table, {"frame_index", "timestamp_ns"}));
  std::vector<int64_t> timestamps;
  for (const DelimitedTable::Row& row : table.rows()) {
    A3D_ASSIGN_OR_RETURN(int64_t index, table.GetInt(row, 0));
    A3D_ASSIGN_OR_RETURN(int64_t t, table.GetInt(row, 1));
    if (index != static_cast<int64_t>(timestamps.size())) {
      return absl::InvalidArgumentError(absl::StrCat(table.Where(row), ": column 'frame_index': ",
                                                     index, ", expected ", timestamps.size()));
    }
    if (!timestamps.empty() && t <= timestamps.back()) {
      return absl::InvalidArgumentError(absl::StrCat(table.Where(row), ": column 'timestamp_ns': ",
                                                     t, " is not after the previous ", timestamps.back()));
    }
    timestamps.push_back(t);
  }
  return timestamps;
}

std::string FormatStreamCsv(const ExtraStream& stream) {
  std::string out = "timestamp_ns";
  for (const std::string& column : stream.columns) absl::StrAppend(&out, ",", column);
  out += "\n";
  const size_t width = stream.columns.size();
  for (size_t i = 0; i < stream.timestamps_ns.size(); ++i) {
    absl::StrAppend(&out, stream.timestamps_ns[i]);
    for (size_t c = 0; c < width; ++c) absl::StrAppend(&out, ",", FormatOptional(stream.values[i * width + c]));
    out += "\n";
  }
  return out;
}

absl::StatusOr<ExtraStream> ReadStreamCsv(const fs::path& path, std::string name) {
  A3D_ASSIGN_OR_RETURN(DelimitedTable table, DelimitedTable::Read(path, {.delimiter = ','}));
  A3D_RETURN_IF_ERROR(RequireColumnsInOrder(table, {"timestamp_ns"}));
  ExtraStream stream;
  stream.name = std::move(name);
  stream.columns.assign(table.columns().begin() + 1, table.columns().end());
  for (const DelimitedTable::Row& row : table.rows()) {
    A3D_ASSIGN_OR_RETURN(int64_t t, table.GetInt(row, 0));
    if (!stream.timestamps_ns.empty() && t < stream.timestamps_ns.back()) {
      return absl::InvalidArgumentError(absl::StrCat(table.Where(row), ": column 'timestamp_ns' goes back in time"));
    }
    stream.timestamps_ns.push_back(t);
    for (size_t c = 1; c < table.columns().size(); ++c) {
      A3D_ASSIGN_OR_RETURN(std::optional<double> v, OptionalDouble(table, row, static_cast<int>(c)));
      stream.values.push_back(v.value_or(std::numeric_limits<double>::quiet_NaN()));
    }
  }
  return stream;
}

std::string FormatEventsCsv(const std::vector<RecordingEvent>& events) {
  std::string out = "kind,start_ns,end_ns,label\n";
  for (const RecordingEvent& e : events) {
    absl::StrAppend(&out, e.kind, ",", e.start_ns, ",", e.end_ns, ",\"", e.label, "\"\n");
  }
  return out;
}

absl::StatusOr<std::vector<RecordingEvent>> ReadEventsCsv(const fs::path& path) {
  A3D_ASSIGN_OR_RETURN(DelimitedTable table, DelimitedTable::Read(path, {.delimiter = ','}));
  A3D_RETURN_IF_ERROR(RequireColumnsInOrder(table, {"kind", "start_ns", "end_ns", "label"}));
  std::vector<RecordingEvent> events;
  for (const DelimitedTable::Row& row : table.rows()) {
    RecordingEvent event;
    event.kind = row.fields[0];
    A3D_ASSIGN_OR_RETURN(event.start_ns, table.GetInt(row, 1));
    A3D_ASSIGN_OR_RETURN(event.end_ns, table.GetInt(row, 2));
    event.label = row.fields[3];
    events.push_back(std::move(event));
  }
  return events;
}

std::string FormatSceneTimestamps(const std::vector<int64_t>& timestamps_ns) {
  std::string out = "frame_index,timestamp_ns\n";
  for (size_t i = 0; i < timestamps_ns.size(); ++i) absl::StrAppend(&out, i, ",", timestamps_ns[i], "\n");
  return out;
}

// ---------------------------------------------------------------- recording.json
absl::StatusOr<json> ReadMetadataJson(const fs::path& dir) {
  const fs::path path = dir / kMetadataFile;
  A3D_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path));
  json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return absl::InvalidArgumentError(absl::StrCat(path.string(), ": not valid JSON"));
  if (j.value("format", "") != kRecordingFormatName) {
    return absl::InvalidArgumentError(absl::StrCat(path.string(), ": key 'format' must be '",
                                                   kRecordingFormatName, "'"));
  }
  const int version = j.value("version", 0);
  if (version < 1 || version > kRecordingFormatVersion) {
    return absl::InvalidArgumentError(absl::StrCat(path.string(), ": key 'version' is ", version,
                                                   ", this build reads versions 1..", kRecordingFormatVersion));
  }
  return j;
}

// Everything in recording.json except the file contents; nlohmann throws on missing keys
// and wrong types, which the caller turns into an error naming recording.json.
absl::Status ParseMetadata(const json& j, const fs::path& dir, Recording* recording) {
  recording->source_format = j.value("source_format", "");
  recording->device = j.value("device", "");
  if (j.contains("scene_size") && !j["scene_size"].is_null()) {
    const auto size = j["scene_size"].get<std::vector<int>>();
    if (size.size() != 2) return absl::InvalidArgumentError("key 'scene_size' must be [width, height]");
    recording->scene_video.width = size[0];
    recording->scene_video.height = size[1];
  }
  if (j.contains("scene_camera") && !j["scene_camera"].is_null()) {
    A3D_ASSIGN_OR_RETURN(Camera camera, CameraFromJson(j["scene_camera"]));
    recording->scene_camera = camera;
  }
  if (j.contains("scene_video") && !j["scene_video"].is_null()) {
    recording->scene_video.video_path = dir / j["scene_video"].get<std::string>();
    A3D_RETURN_IF_ERROR(CheckExists(recording->scene_video.video_path, "scene video named in recording.json"));
  }
  if (j.contains("metadata")) {
    for (const auto& [key, value] : j["metadata"].items()) {
      recording->metadata[key] = value.is_string() ? value.get<std::string>() : value.dump();
    }
  }
  return absl::OkStatus();
}

absl::Status ReadFiles(const json& j, const fs::path& dir, Recording* recording) {
  A3D_ASSIGN_OR_RETURN(recording->gaze, ReadGazeCsv(dir / kGazeFile));
  if (fs::exists(dir / kSceneTimestampsFile)) {
    A3D_ASSIGN_OR_RETURN(recording->scene_video.frame_timestamps_ns,
                         ReadSceneTimestamps(dir / kSceneTimestampsFile));
  }
  if (fs::exists(dir / kEventsFile)) {
    A3D_ASSIGN_OR_RETURN(recording->events, ReadEventsCsv(dir / kEventsFile));
  }
  for (const json& entry : j.value("streams", json::array())) {
    const std::string name = entry.at("name").get<std::string>();
    A3D_ASSIGN_OR_RETURN(ExtraStream stream, ReadStreamCsv(dir / entry.at("file").get<std::string>(), name));
    recording->streams.push_back(std::move(stream));
  }
  return absl::OkStatus();
}

json MetadataToJson(const Recording& recording, const std::string& video_name) {
  json j = {{"format", kRecordingFormatName},
            {"version", kRecordingFormatVersion},
            {"source_format", recording.source_format},
            {"device", recording.device},
            {"scene_camera", recording.scene_camera ? CameraToJson(*recording.scene_camera) : json()},
            {"scene_video", video_name.empty() ? json() : json(video_name)},
            {"scene_size", recording.scene_video.width > 0
                               ? json::array({recording.scene_video.width, recording.scene_video.height})
                               : json()},
            {"metadata", recording.metadata}};
  json streams = json::array();
  for (const ExtraStream& stream : recording.streams) {
    streams.push_back({{"name", stream.name}, {"file", "streams/" + stream.name + ".csv"}});
  }
  j["streams"] = streams;
  return j;
}

absl::Status CheckStreamName(const std::string& name) {
  for (char c : name) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-')) {
      return absl::InvalidArgumentError(absl::StrCat("stream name '", name,
                                                     "' may only contain letters, digits, '_' and '-'"));
    }
  }
  return name.empty() ? absl::InvalidArgumentError("empty stream name") : absl::OkStatus();
}

absl::StatusOr<std::string> PlaceVideo(const Recording& recording, const fs::path& dir,
                                       const WriteRecordingOptions& options) {
  const fs::path& source = recording.scene_video.video_path;
  if (source.empty()) return std::string();
  A3D_RETURN_IF_ERROR(CheckExists(source, "scene video"));
  if (!options.copy_video) return fs::absolute(source).string();
  const std::string name = "scene" + source.extension().string();
  std::error_code error;
  fs::copy_file(source, dir / name, error);
  if (error) return absl::InternalError(absl::StrCat("copying ", source.string(), ": ", error.message()));
  return name;
}

absl::Status WriteContents(const Recording& recording, const fs::path& dir,
                           const WriteRecordingOptions& options) {
  A3D_ASSIGN_OR_RETURN(std::string video_name, PlaceVideo(recording, dir, options));
  A3D_RETURN_IF_ERROR(WriteGazeCsv(recording.gaze, dir / kGazeFile));
  if (!recording.scene_video.frame_timestamps_ns.empty()) {
    A3D_RETURN_IF_ERROR(
        WriteSceneTimestampsCsv(recording.scene_video.frame_timestamps_ns, dir / kSceneTimestampsFile));
  }
  if (!recording.events.empty()) {
    A3D_RETURN_IF_ERROR(WriteFileAtomically(dir / kEventsFile, FormatEventsCsv(recording.events)));
  }
  if (!recording.streams.empty()) fs::create_directories(dir / "streams");
  for (const ExtraStream& stream : recording.streams) {
    A3D_RETURN_IF_ERROR(CheckStreamName(stream.name));
    A3D_RETURN_IF_ERROR(WriteFileAtomically(dir / "streams" / (stream.name + ".csv"), FormatStreamCsv(stream)));
  }
  return WriteFileAtomically(dir / kMetadataFile, MetadataToJson(recording, video_name).dump(2) + "\n");
}

}  // namespace

bool IsNeutralRecording(const fs::path& dir) {
  if (!fs::is_regular_file(dir / kMetadataFile)) return false;
  return ReadMetadataJson(dir).ok();
}

absl::StatusOr<Recording> ReadNeutralRecording(const fs::path& dir) {
  A3D_ASSIGN_OR_RETURN(json j, ReadMetadataJson(dir));
  Recording recording;
  try {
    A3D_RETURN_IF_ERROR(ParseMetadata(j, dir, &recording));
    A3D_RETURN_IF_ERROR(ReadFiles(j, dir, &recording));
  } catch (const json::exception& error) {
    return absl::InvalidArgumentError(absl::StrCat((dir / kMetadataFile).string(), ": ", error.what()));
  }
  A3D_RETURN_IF_ERROR(Annotate(ValidateRecording(recording), dir.string()));
  return recording;
}

absl::Status WriteGazeCsv(const std::vector<GazeSample>& gaze, const fs::path& path) {
  return WriteFileAtomically(path, FormatGazeCsv(gaze));
}

absl::Status WriteSceneTimestampsCsv(const std::vector<int64_t>& timestamps_ns, const fs::path& path) {
  return WriteFileAtomically(path, FormatSceneTimestamps(timestamps_ns));
}

absl::Status WriteNeutralRecording(const Recording& recording, const fs::path& dir,
                                   const WriteRecordingOptions& options) {
  A3D_RETURN_IF_ERROR(Annotate(ValidateRecording(recording), "recording to write"));
  if (fs::exists(dir) && !options.overwrite) {
    return absl::AlreadyExistsError(absl::StrCat(dir.string(), " already exists"));
  }
  const fs::path parent = fs::absolute(dir).parent_path();
  fs::create_directories(parent);
  const fs::path staging = parent / absl::StrCat(".", dir.filename().string(), ".partial", std::random_device()());
  fs::create_directories(staging);
  absl::Status status = WriteContents(recording, staging, options);
  std::error_code error;
  if (status.ok()) {
    if (fs::exists(dir)) fs::remove_all(dir, error);
    fs::rename(staging, dir, error);
    if (error) status = absl::InternalError(absl::StrCat("renaming into ", dir.string(), ": ", error.message()));
  }
  if (!status.ok()) fs::remove_all(staging, error);
  return status;
}

}  // namespace a3d

// Pupil Labs Neon native recordings (the folder the Neon Companion app writes; also
// "Native Recording Data" from Pupil Cloud). Layout, as read by pupil-labs/pl-neon-recording:
//   info.json                         start_time/duration (ns), serials, gaze_frequency
//   manifest.json                     name, size and CRC-32 of every file (truncation check)
//   calibration.bin                   scene camera matrix + 8 distortion coefficients (CRC'd)
//   gaze_200hz.raw/.time | gaze ps<N>.raw/.time   float32 x, y (scene px) + int64 ns
//   worn_200hz.raw | worn ps<N>.raw   uint8 per gaze sample, > 0 = glasses worn
//   gaze_right ps<N>.raw              right-eye monocular gaze, float32 x, y
//   eye_state ps<N>.raw/.time         pupil diameters, eyeball centres, optical axes (mm)
//   imu ps<N>.raw/.time               imu.dtype records (gyro deg/s, accel g, quaternion)
//   blinks / fixations ps<N>.raw      event records (blinks.dtype, fixations.dtype)
//   event.txt/.time                   markers, one name per line
//   Neon Scene Camera v1 ps<N>.time   scene frame timestamps; .mp4 beside it (optional)
// Record layouts come from the *.dtype files in the folder itself (numpy dtype lists).

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <regex>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <zlib.h>

#include "absl/strings/str_cat.h"
#include "core/capture/video_probe.h"
#include "core/importers/importer.h"
#include "core/importers/importer_util.h"
#include "core/util/file_io.h"
#include "core/util/logging.h"
#include "core/util/status.h"

namespace a3d {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

constexpr int kNeonSceneWidth = 1600;   // Neon scene camera, fixed by the hardware
constexpr int kNeonSceneHeight = 1200;

// ------------------------------------------------------------------ numpy-style records
struct Field {
  std::string name;
  std::string type;  // float32, float64, int32, int64, uint8, ...
  size_t offset = 0;
  size_t size = 0;
};

struct RecordLayout {
  std::vector<Field> fields;
  size_t record_size = 0;
  const Field* Find(std::string_view name) const {
    for (const Field& f : fields) {
      if (f.name == name) return &f;
    }
    return nullptr;
  }
};

size_t TypeSize(const std::string& type) {
  static const std::map<std::string, size_t> kSizes = {
      {"float32", 4}, {"float64", 8}, {"int32", 4}, {"int64", 8}, {"uint32", 4},
      {"uint64", 8},  {"uint8", 1},   {"int8", 1},  {"int16", 2}, {"uint16", 2}};
  const auto it = kSizes.find(type);
  return it == kSizes.end() ? 0 : it->second;
}

// Parses a .dtype file: a Python list of ("name", "type") tuples.
absl::StatusOr<RecordLayout> ReadLayout(const fs::path& path) {
  A3D_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path));
  static const std::regex kTuple(R"re(\(\s*"([^"]+)"\s*,\s*"([^"]+)"\s*\))re");
  RecordLayout layout;
  for (auto it = std::sregex_iterator(text.begin(), text.end(), kTuple); it != std::sregex_iterator(); ++it) {
    Field field{(*it)[1], (*it)[2], layout.record_size, TypeSize((*it)[2])};
    if (field.size == 0) {
      return absl::InvalidArgumentError(absl::StrCat(path.string(), ": field '", field.name,
                                                     "' has unsupported type '", field.type, "'"));
    }
    layout.record_size += field.size;
    layout.fields.push_back(std::move(field));
  }
  if (layout.fields.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(path.string(), ": no (\"name\", \"type\") fields"));
  }
  return layout;
}

double ReadValue(const char* record, const Field& field) {
  auto as = [&](auto zero) {
    decltype(zero) value;
    std::memcpy(&value, record + field.offset, sizeof(value));
    return static_cast<double>(value);
  };
  if (field.type == "float32") return as(float{});
  if (field.type == "float64") return as(double{});
  if (field.type == "int32") return as(int32_t{});
  if (field.type == "int64") return as(int64_t{});
  if (field.type == "uint32") return as(uint32_t{});
  if (field.type == "uint64") return as(uint64_t{});
  if (field.type == "int16") return as(int16_t{});
  if (field.type == "uint16") return as(uint16_t{});
  if (field.type == "int8") return as(int8_t{});
  return as(uint8_t{});
}

int64_t ReadInt64(const char* record, const Field& field) {
  if (field.type == "int64" || field.type == "uint64") {
    int64_t value;
    std::memcpy(&value, record + field.offset, sizeof(value));
    return value;
  }
  return static_cast<int64_t>(ReadValue(record, field));
}

// A binary file of fixed-size records; a size that is not a whole number of records is a
// truncated or foreign file.
struct RawRecords {
  std::string bytes;
  size_t record_size = 0;
  size_t count() const { return record_size ? bytes.size() / record_size : 0; }
  const char* record(size_t i) const { return bytes.data() + i * record_size; }
};

absl::StatusOr<RawRecords> ReadRaw(const fs::path& path, size_t record_size) {
  A3D_ASSIGN_OR_RETURN(std::string bytes, ReadFileToString(path));
  if (bytes.size() % record_size != 0) {
    return absl::DataLossError(absl::StrCat(path.filename().string(), ": ", bytes.size(),
                                            " bytes is not a whole number of ", record_size,
                                            "-byte records (truncated?)"));
  }
  return RawRecords{std::move(bytes), record_size};
}

absl::StatusOr<std::vector<int64_t>> ReadTimes(const fs::path& path) {
  A3D_ASSIGN_OR_RETURN(RawRecords raw, ReadRaw(path, sizeof(int64_t)));
  std::vector<int64_t> times(raw.count());
  std::memcpy(times.data(), raw.bytes.data(), raw.bytes.size());
  for (size_t i = 1; i < times.size(); ++i) {
    if (times[i] < times[i - 1]) {
      return absl::InvalidArgumentError(absl::StrCat(path.filename().string(), ": record ", i,
                                                     ": timestamp ", times[i], " ns is earlier than the previous ",
                                                     times[i - 1]));
    }
  }
  return times;
}

// Sorted multi-part files "<stem> ps1<ext>", "<stem> ps2<ext>", ...
std::vector<fs::path> FindParts(const fs::path& dir, const std::string& stem, const std::string& ext) {
  std::vector<std::pair<int, fs::path>> parts;
  const std::regex pattern(stem + R"( ps(\d+))" + ext);
  for (const auto& entry : fs::directory_iterator(dir)) {
    std::smatch match;
    const std::string name = entry.path().filename().string();
    if (std::regex_match(name, match, pattern)) parts.emplace_back(std::stoi(match[1]), entry.path());
  }
  std::sort(parts.begin(), parts.end());
  std::vector<fs::path> paths;
  for (auto& [index, path] : parts) paths.push_back(path);
  return paths;
}

// ------------------------------------------------------------------ integrity
// Checks every file the manifest lists and that is present against its size and CRC-32,
// so a truncated or damaged copy is caught before it is parsed.
absl::Status VerifyManifest(const fs::path& dir) {
  const fs::path manifest_path = dir / "manifest.json";
  if (!fs::exists(manifest_path)) return absl::OkStatus();
  A3D_ASSIGN_OR_RETURN(std::string text, ReadFileToString(manifest_path));
  const json manifest = json::parse(text, nullptr, false);
  if (!manifest.is_array()) return absl::InvalidArgumentError(absl::StrCat(manifest_path.string(), ": not a JSON array"));
  for (size_t i = 0; i < manifest.size(); ++i) {
    const json& entry = manifest[i];
    if (!entry.is_object() || !entry.contains("name") || !entry.contains("size")) {
      return absl::InvalidArgumentError(absl::StrCat(manifest_path.string(), ": entry ", i, ": needs 'name' and 'size'"));
    }
    const fs::path file = dir / entry["name"].get<std::string>();
    if (!fs::exists(file)) continue;  // videos and logs are often left out of shared copies
    const auto size = static_cast<int64_t>(fs::file_size(file));
    if (size != entry["size"].get<int64_t>()) {
      return absl::DataLossError(absl::StrCat(file.filename().string(), ": ", size,
                                              " bytes, manifest.json says ", entry["size"].get<int64_t>(),
                                              " (truncated or damaged copy)"));
    }
    if (entry.contains("crc") && size < (int64_t{64} << 20)) {
      A3D_ASSIGN_OR_RETURN(std::string bytes, ReadFileToString(file));
      const uLong crc = crc32(0L, reinterpret_cast<const Bytef*>(bytes.data()), static_cast<uInt>(bytes.size()));
      if (fmt::format("{:x}", crc) != entry["crc"].get<std::string>()) {
        return absl::DataLossError(absl::StrCat(file.filename().string(), ": CRC-32 ", fmt::format("{:x}", crc),
                                                " does not match manifest.json's ", entry["crc"].get<std::string>()));
      }
    }
  }
  return absl::OkStatus();
}

// ------------------------------------------------------------------ calibration
// calibration.bin: u8 version, 6-byte serial, then per camera (scene, right eye, left eye)
// a 3x3 matrix, 8 distortion coefficients and a 4x4 extrinsic matrix (float64), u32 CRC-32.
absl::StatusOr<Camera> ReadSceneCalibration(const fs::path& path) {
  A3D_ASSIGN_OR_RETURN(std::string bytes, ReadFileToString(path));
  constexpr size_t kPerCamera = (9 + 8 + 16) * sizeof(double);
  constexpr size_t kExpected = 1 + 6 + 3 * kPerCamera + 4;
  if (bytes.size() != kExpected) {
    return absl::DataLossError(absl::StrCat(path.filename().string(), ": ", bytes.size(), " bytes, expected ",
                                            kExpected, " (version 1 layout)"));
  }
  uint32_t stored_crc;
  std::memcpy(&stored_crc, bytes.data() + kExpected - 4, 4);
  if (crc32(0L, reinterpret_cast<const Bytef*>(bytes.data()), kExpected - 4) != stored_crc) {
    return absl::DataLossError(absl::StrCat(path.filename().string(), ": CRC-32 mismatch (damaged file)"));
  }
  double values[17];
  std::memcpy(values, bytes.data() + 7, sizeof(values));
  Camera camera = Camera::Pinhole(kNeonSceneWidth, kNeonSceneHeight, values[0], values[4], values[2], values[5]);
  camera.model = CameraModelType::kOpenCvRadTan;
  camera.distortion.assign(values + 9, values + 17);
  A3D_RETURN_IF_ERROR(Annotate(camera.Validate(), path.filename().string()));
  return camera;
}

// ------------------------------------------------------------------ streams
struct GazeFiles {
  fs::path raw, time, worn;
};

// gaze_200hz (post-processed at full rate, when present) wins over the real-time parts.
absl::StatusOr<GazeFiles> FindGazeFiles(const fs::path& dir) {
  if (fs::exists(dir / "gaze_200hz.raw") && fs::exists(dir / "gaze_200hz.time")) {
    return GazeFiles{dir / "gaze_200hz.raw", dir / "gaze_200hz.time", dir / "worn_200hz.raw"};
  }
  const std::vector<fs::path> raws = FindParts(dir, "gaze", R"(\.raw)");
  if (raws.empty()) {
    return absl::NotFoundError(absl::StrCat(dir.string(), ": no gaze_200hz.raw or 'gaze ps1.raw': not a Neon recording"));
  }
  if (raws.size() > 1) A3D_LOG_WARN("{}: using the first of {} gaze parts", dir.string(), raws.size());
  fs::path time = raws[0];
  time.replace_extension(".time");
  fs::path worn = dir / ("worn" + raws[0].filename().string().substr(4));
  return GazeFiles{raws[0], time, worn};
}

absl::StatusOr<std::vector<GazeSample>> ReadGaze(const fs::path& dir) {
  A3D_ASSIGN_OR_RETURN(GazeFiles files, FindGazeFiles(dir));
  A3D_ASSIGN_OR_RETURN(std::vector<int64_t> times, ReadTimes(files.time));
  A3D_ASSIGN_OR_RETURN(RawRecords raw, ReadRaw(files.raw, 2 * sizeof(float)));
  const std::string raw_name = files.raw.filename().string();
  if (raw.count() != times.size()) {
    return absl::DataLossError(absl::StrCat(raw_name, ": ", raw.count(), " records but ",
                                            files.time.filename().string(), " has ", times.size()));
  }
  std::string worn;
  if (fs::exists(files.worn)) {
    A3D_ASSIGN_OR_RETURN(worn, ReadFileToString(files.worn));
    if (worn.size() != times.size()) {
      return absl::DataLossError(absl::StrCat(files.worn.filename().string(), ": ", worn.size(),
                                              " records, expected one per gaze sample (", times.size(), ")"));
    }
  }
  std::vector<GazeSample> gaze(times.size());
  for (size_t i = 0; i < times.size(); ++i) {
    float xy[2];
    std::memcpy(xy, raw.record(i), sizeof(xy));
    GazeSample& sample = gaze[i];
    sample.timestamp_ns = times[i];
    sample.valid = worn.empty() || static_cast<unsigned char>(worn[i]) > 0;
    if (!sample.valid) continue;
    for (int axis = 0; axis < 2; ++axis) {
      if (!std::isfinite(xy[axis])) {
        return absl::InvalidArgumentError(absl::StrCat(raw_name, ": record ", i, ": field ", axis == 0 ? "x" : "y",
                                                       " is ", std::isnan(xy[axis]) ? "NaN" : "infinite",
                                                       " in a sample marked worn"));
      }
    }
    sample.gaze_px = Eigen::Vector2d(xy[0], xy[1]);
  }
  return gaze;
}

// Reads "<stem> ps1.raw" + ".time" with the layout of "<stem>.dtype".
struct TimedRecords {
  RecordLayout layout;
  RawRecords raw;
  std::vector<int64_t> times;
};

absl::StatusOr<std::optional<TimedRecords>> ReadTimedRecords(const fs::path& dir, const std::string& stem) {
  const std::vector<fs::path> raws = FindParts(dir, stem, R"(\.raw)");
  if (raws.empty() || !fs::exists(dir / (stem + ".dtype"))) return std::optional<TimedRecords>();
  TimedRecords records;
  A3D_ASSIGN_OR_RETURN(records.layout, ReadLayout(dir / (stem + ".dtype")));
  A3D_ASSIGN_OR_RETURN(records.raw, ReadRaw(raws[0], records.layout.record_size));
  fs::path time = raws[0];
  time.replace_extension(".time");
  A3D_ASSIGN_OR_RETURN(records.times, ReadTimes(time));
  if (records.times.size() != records.raw.count()) {
    return absl::DataLossError(absl::StrCat(raws[0].filename().string(), ": ", records.raw.count(),
                                            " records but ", time.filename().string(), " has ", records.times.size()));
  }
  return std::optional<TimedRecords>(std::move(records));
}

double FieldOrNaN(const TimedRecords& records, size_t i, std::string_view name) {
  const Field* field = records.layout.Find(name);
  return field ? ReadValue(records.raw.record(i), *field) : std::numeric_limits<double>::quiet_NaN();
}

EyeSample MakeEye(const TimedRecords& state, size_t i, const std::string& side) {
  EyeSample eye;
  eye.pupil_diameter_mm = FieldOrNaN(state, i, "pupil_diameter_" + side + "_mm");
  const Eigen::Vector3d centre(FieldOrNaN(state, i, "eyeball_center_" + side + "_x"),
                               FieldOrNaN(state, i, "eyeball_center_" + side + "_y"),
                               FieldOrNaN(state, i, "eyeball_center_" + side + "_z"));
  const Eigen::Vector3d axis(FieldOrNaN(state, i, "optical_axis_" + side + "_x"),
                             FieldOrNaN(state, i, "optical_axis_" + side + "_y"),
                             FieldOrNaN(state, i, "optical_axis_" + side + "_z"));
  if (centre.allFinite()) eye.gaze_origin_mm = centre;
  if (axis.allFinite() && axis.norm() > 0) eye.gaze_direction = axis.normalized();
  eye.valid = std::isfinite(eye.pupil_diameter_mm) || eye.gaze_direction.has_value();
  return eye;
}

// Per-eye data from eye_state, joined to gaze by identical timestamps (Neon writes both
// from the same eye-camera frame).
absl::Status AttachEyeStates(const fs::path& dir, std::vector<GazeSample>* gaze) {
  A3D_ASSIGN_OR_RETURN(std::optional<TimedRecords> state, ReadTimedRecords(dir, "eye_state"));
  if (!state) return absl::OkStatus();
  std::map<int64_t, size_t> index_by_time;
  for (size_t i = 0; i < state->times.size(); ++i) index_by_time.emplace(state->times[i], i);
  for (GazeSample& sample : *gaze) {
    const auto it = index_by_time.find(sample.timestamp_ns);
    if (it == index_by_time.end()) continue;
    sample.left = MakeEye(*state, it->second, "left");
    sample.right = MakeEye(*state, it->second, "right");
  }
  return absl::OkStatus();
}

absl::Status AddImuStream(const fs::path& dir, Recording* recording) {
  A3D_ASSIGN_OR_RETURN(std::optional<TimedRecords> imu, ReadTimedRecords(dir, "imu"));
  if (!imu) return absl::OkStatus();
  // imu.dtype units (pl-neon-recording): gyro deg/s, accel g, orientation quaternion.
  const std::vector<std::pair<std::string, std::string>> kColumns = {
      {"gyro_x", "gyro_x_deg_s"},   {"gyro_y", "gyro_y_deg_s"},   {"gyro_z", "gyro_z_deg_s"},
      {"accel_x", "accel_x_g"},     {"accel_y", "accel_y_g"},     {"accel_z", "accel_z_g"},
      {"quaternion_w", "quat_w"},   {"quaternion_x", "quat_x"},   {"quaternion_y", "quat_y"},
      {"quaternion_z", "quat_z"}};
  ExtraStream stream;
  stream.name = "imu";
  for (const auto& [field, column] : kColumns) stream.columns.push_back(column);
  stream.timestamps_ns = imu->times;
  for (size_t i = 0; i < imu->times.size(); ++i) {
    for (const auto& [field, column] : kColumns) stream.values.push_back(FieldOrNaN(*imu, i, field));
  }
  recording->streams.push_back(std::move(stream));
  return absl::OkStatus();
}

// blinks and fixations: event_type 0 = saccade, 1 = fixation (pl-neon-recording); blinks.
absl::Status AddEvents(const fs::path& dir, const std::string& stem, Recording* recording) {
  A3D_ASSIGN_OR_RETURN(std::optional<TimedRecords> events, ReadTimedRecords(dir, stem));
  if (!events) return absl::OkStatus();
  const Field* start = events->layout.Find("start_timestamp_ns");
  const Field* end = events->layout.Find("end_timestamp_ns");
  if (!start || !end) {
    return absl::InvalidArgumentError(absl::StrCat(stem, ".dtype: needs start_timestamp_ns and end_timestamp_ns"));
  }
  for (size_t i = 0; i < events->raw.count(); ++i) {
    RecordingEvent event;
    event.start_ns = ReadInt64(events->raw.record(i), *start);
    event.end_ns = ReadInt64(events->raw.record(i), *end);
    if (stem == "blinks") {
      event.kind = "blink";
    } else {
      event.kind = FieldOrNaN(*events, i, "event_type") == 0 ? "saccade" : "fixation";
    }
    if (event.end_ns < event.start_ns) {
      return absl::InvalidArgumentError(absl::StrCat(stem, " ps1.raw: record ", i, ": end_timestamp_ns before start"));
    }
    recording->events.push_back(std::move(event));
  }
  return absl::OkStatus();
}

absl::Status AddMarkers(const fs::path& dir, Recording* recording) {
  if (!fs::exists(dir / "event.txt") || !fs::exists(dir / "event.time")) return absl::OkStatus();
  A3D_ASSIGN_OR_RETURN(std::string names, ReadFileToString(dir / "event.txt"));
  A3D_ASSIGN_OR_RETURN(std::vector<int64_t> times, ReadTimes(dir / "event.time"));
  std::vector<std::string> lines;
  std::stringstream stream(names);
  for (std::string line; std::getline(stream, line);) {
    if (!line.empty()) lines.push_back(line);
  }
  if (lines.size() != times.size()) {
    return absl::DataLossError(absl::StrCat("event.txt: ", lines.size(), " names but event.time has ", times.size()));
  }
  for (size_t i = 0; i < lines.size(); ++i) recording->events.push_back({"marker", times[i], times[i], lines[i]});
  return absl::OkStatus();
}

absl::Status ReadInfo(const fs::path& dir, Recording* recording) {
  const fs::path path = dir / "info.json";
  A3D_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path));
  const json info = json::parse(text, nullptr, false);
  if (!info.is_object()) return absl::InvalidArgumentError(absl::StrCat(path.string(), ": not a JSON object"));
  try {
    recording->device = absl::StrCat("Pupil Labs Neon, module ", info.value("module_serial_number", "?"));
    for (const char* key : {"recording_id", "wearer_id", "app_version", "data_format_version", "gaze_mode"}) {
      if (info.contains(key) && info[key].is_string()) recording->metadata[key] = info[key].get<std::string>();
    }
    // info.json gives start_time and duration in ns; the names here say so.
    const std::pair<const char*, const char*> kNumbers[] = {
        {"start_time", "start_time_ns"}, {"duration", "duration_ns"}, {"gaze_frequency", "gaze_frequency_hz"}};
    for (const auto& [key, name] : kNumbers) {
      if (info.contains(key)) recording->metadata[name] = info[key].dump();
    }
  } catch (const json::exception& error) {
    return absl::InvalidArgumentError(absl::StrCat(path.string(), ": ", error.what()));
  }
  return absl::OkStatus();
}

// Frame timestamps, the video when present, the image size and the camera.
absl::StatusOr<importer_internal::SceneGeometry> ReadScene(const fs::path& dir, const ImportOptions& options,
                                                           Recording* recording) {
  const std::vector<fs::path> times = FindParts(dir, "Neon Scene Camera v1", R"(\.time)");
  if (!times.empty()) {
    A3D_ASSIGN_OR_RETURN(recording->scene_video.frame_timestamps_ns, ReadTimes(times[0]));
  }
  std::optional<fs::path> video = options.video_path;
  if (!video && fs::exists(dir / "Neon Scene Camera v1 ps1.mp4")) video = dir / "Neon Scene Camera v1 ps1.mp4";
  std::optional<Camera> device_camera;
  if (fs::exists(dir / "calibration.bin")) {
    A3D_ASSIGN_OR_RETURN(device_camera, ReadSceneCalibration(dir / "calibration.bin"));
  }
  A3D_ASSIGN_OR_RETURN(importer_internal::SceneGeometry scene,
                       importer_internal::ResolveSceneGeometry(video, options, device_camera,
                                                               std::pair(kNeonSceneWidth, kNeonSceneHeight),
                                                               ToAbsl(dir.string())));
  importer_internal::AssignSceneCamera(options, device_camera, scene, recording);
  return scene;
}

}  // namespace

absl::StatusOr<Recording> ImportNeonNative(const fs::path& dir, const ImportOptions& options) {
  if (!fs::is_directory(dir)) return absl::NotFoundError(absl::StrCat(dir.string(), ": not a directory"));
  A3D_RETURN_IF_ERROR(VerifyManifest(dir));
  Recording recording;
  recording.source_format = "neon";
  A3D_RETURN_IF_ERROR(ReadInfo(dir, &recording));
  A3D_ASSIGN_OR_RETURN(const importer_internal::SceneGeometry scene, ReadScene(dir, options, &recording));
  A3D_ASSIGN_OR_RETURN(recording.gaze, ReadGaze(dir));
  A3D_RETURN_IF_ERROR(AttachEyeStates(dir, &recording.gaze));
  A3D_RETURN_IF_ERROR(AddImuStream(dir, &recording));
  A3D_RETURN_IF_ERROR(AddEvents(dir, "blinks", &recording));
  A3D_RETURN_IF_ERROR(AddEvents(dir, "fixations", &recording));
  A3D_RETURN_IF_ERROR(AddMarkers(dir, &recording));
  return importer_internal::FinishRecording(scene, ToAbsl(dir.string()), std::move(recording));
}

}  // namespace a3d

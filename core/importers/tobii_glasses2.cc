// Tobii Pro Glasses 2: the SD-card recording as the glasses write it.
//   <recording>/recording.json, participant.json, sysinfo.json      (metadata, optional)
//   <recording>/segments/<n>/livedata.json.gz                       (all data streams)
//   <recording>/segments/<n>/et.tslv.gz                             (scene camera calibration)
//   <recording>/segments/<n>/fullstream.mp4                         (scene video, optional)
// livedata records are interleaved and only monotonic per record type, so every type has its
// own monotonicity check. See docs/formats_importers.md for the field mapping.

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <map>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "core/importers/importer.h"
#include "core/importers/importer_util.h"
#include "core/importers/json_records.h"
#include "core/util/file_io.h"
#include "core/util/logging.h"
#include "core/util/status.h"

namespace a3d {
namespace {

namespace fs = std::filesystem;
namespace ii = importer_internal;
using ii::Json;

// The G2 scene camera image, used when neither a video nor a calibration gives the size
// (Tobii Pro Glasses 2 user manual; also the resolution in the sample's et.tslv camera record).
constexpr std::pair<int, int> kG2SceneSize{1920, 1080};
constexpr int64_t kMaxTimestampUs = std::numeric_limits<int64_t>::max() / 1000;
constexpr int kTslvCameraType = 300;  // et.tslv record holding the scene camera calibration

// gidx (gaze index) joins the per-eye records to their gaze point within a segment.
using GazeKey = std::pair<size_t, int64_t>;  // (segment, gidx)

struct G2GazePoint {
  int64_t ts_us = 0;
  bool valid = false;
  GazeKey key;
  Eigen::Vector2d gp = Eigen::Vector2d::Zero();
};

// Per-eye parts joined by gidx; each part is set only when its record has s == 0.
struct G2Eye {
  std::optional<double> pupil_diameter_mm;
  std::optional<Eigen::Vector3d> pupil_centre_mm;
  std::optional<Eigen::Vector3d> gaze_direction;
};

struct G2Data {
  std::vector<G2GazePoint> gaze;
  std::map<GazeKey, G2Eye> left_by_gidx;
  std::map<GazeKey, G2Eye> right_by_gidx;
  size_t segment = 0;  // index of the segment being parsed
  ExtraStream accelerometer = ii::AccelerometerStream();
  ExtraStream gyroscope = ii::GyroscopeStream();
  ExtraStream gaze_point_3d = ii::GazePoint3dStream();
  // (ts, vts) in µs of valid vts records, per segment.
  std::vector<std::vector<std::pair<int64_t, int64_t>>> vts_by_segment;
  std::vector<RecordingEvent> events;
  std::map<std::string, ii::MonotonicCheck> checks;  // one per record type (and eye)
  int64_t ignored_records = 0;
};

// What one livedata record carries, by its data key. Empty for unknown records.
std::string RecordKind(const Json& record) {
  for (const char* key : {"gp", "gp3", "pd", "pc", "gd", "ac", "gy", "vts", "evts", "pts"}) {
    if (record.contains(key)) return key;
  }
  if (record.contains("dir") && record.contains("sig")) return "sig";
  if (record.contains("ets")) return "ets";
  return "";
}

absl::Status ParseEyeRecord(const std::string& kind, const Json& record, bool valid,
                            const std::string& where, G2Data* data) {
  const std::string eye = ii::StringMember(record, "eye");
  if (eye != "left" && eye != "right") {
    return absl::InvalidArgumentError(
        absl::StrCat(where, ": field eye: expected \"left\" or \"right\""));
  }
  A3D_ASSIGN_OR_RETURN(const int64_t gidx, ii::ReadIntegerMember(record, "gidx", where));
  G2Eye& part = (eye == "left" ? data->left_by_gidx : data->right_by_gidx)[{data->segment, gidx}];
  if (!valid) return absl::OkStatus();
  if (kind == "pd") {
    A3D_ASSIGN_OR_RETURN(const double pd, ii::ReadNumberMember(record, "pd", where));
    A3D_RETURN_IF_ERROR(ii::CheckFinite({pd}, where, "pd"));
    part.pupil_diameter_mm = pd;
    return absl::OkStatus();
  }
  A3D_ASSIGN_OR_RETURN(const Eigen::VectorXd v, ii::ReadNumbersMember(record, kind, 3, where));
  A3D_RETURN_IF_ERROR(ii::CheckFinite({v[0], v[1], v[2]}, where, kind));
  (kind == "pc" ? part.pupil_centre_mm : part.gaze_direction) = Eigen::Vector3d(v);
  return absl::OkStatus();
}

absl::Status ParseVectorRecord(const std::string& kind, const Json& record, int64_t ts_us,
                               bool valid, const std::string& where, G2Data* data) {
  if (kind == "gp") {
    G2GazePoint point{ts_us, valid, {data->segment, 0}};
    A3D_ASSIGN_OR_RETURN(point.key.second, ii::ReadIntegerMember(record, "gidx", where));
    A3D_ASSIGN_OR_RETURN(const Eigen::VectorXd gp, ii::ReadNumbersMember(record, "gp", 2, where));
    if (valid) A3D_RETURN_IF_ERROR(ii::CheckFinite({gp[0], gp[1]}, where, "gp"));
    point.gp = gp;
    data->gaze.push_back(point);
    return absl::OkStatus();
  }
  if (!valid) return absl::OkStatus();
  A3D_ASSIGN_OR_RETURN(const Eigen::VectorXd v, ii::ReadNumbersMember(record, kind, 3, where));
  A3D_RETURN_IF_ERROR(ii::CheckFinite({v[0], v[1], v[2]}, where, kind));
  ExtraStream* stream = kind == "ac"   ? &data->accelerometer
                        : kind == "gy" ? &data->gyroscope
                                       : &data->gaze_point_3d;
  ii::AppendStreamRow(ts_us * 1000, {v[0], v[1], v[2]}, stream);
  return absl::OkStatus();
}

absl::Status ParseSyncRecord(const std::string& kind, const Json& record, int64_t ts_us, bool valid,
                             const std::string& where, G2Data* data) {
  if (!valid) return absl::OkStatus();
  if (kind == "vts") {
    A3D_ASSIGN_OR_RETURN(const int64_t vts, ii::ReadIntegerMember(record, "vts", where));
    data->vts_by_segment.back().emplace_back(ts_us, vts);
  } else if (kind == "sig") {
    A3D_ASSIGN_OR_RETURN(const int64_t sig, ii::ReadIntegerMember(record, "sig", where));
    data->events.push_back({"sync_port", ts_us * 1000, ts_us * 1000,
                            absl::StrCat(ii::StringMember(record, "dir"), " ", sig)});
  } else if (kind == "ets") {  // API event: {"ets":..,"type":..,"tag":..}
    data->events.push_back(
        {"marker", ts_us * 1000, ts_us * 1000,
         absl::StrCat(ii::StringMember(record, "type"), " ", ii::StringMember(record, "tag"))});
  }
  // "evts" (eye video sync) and "pts" (MPEG-TS sync of the live stream) are not needed.
  return absl::OkStatus();
}

absl::Status ParseRecord(const std::string& where, const Json& record, G2Data* data) {
  A3D_ASSIGN_OR_RETURN(const int64_t ts_us, ii::ReadIntegerMember(record, "ts", where));
  if (std::abs(ts_us) > kMaxTimestampUs) {
    return absl::InvalidArgumentError(
        absl::StrCat(where, ": field ts ", ts_us, " is out of the int64 nanosecond range"));
  }
  A3D_ASSIGN_OR_RETURN(const int64_t status, ii::ReadIntegerMember(record, "s", where));
  const std::string kind = RecordKind(record);
  if (kind.empty()) {
    ++data->ignored_records;
    return absl::OkStatus();
  }
  const bool is_eye = kind == "pd" || kind == "pc" || kind == "gd";
  const std::string stream_key =
      is_eye ? absl::StrCat(kind, " ", ii::StringMember(record, "eye")) : kind;
  auto [check, inserted] = data->checks.try_emplace(stream_key, absl::StrCat(stream_key, " ts"));
  A3D_RETURN_IF_ERROR(check->second.Check(static_cast<double>(ts_us), where));
  const bool valid = status == 0;  // Tobii G2 API: s == 0 means the record is valid
  if (is_eye) return ParseEyeRecord(kind, record, valid, where, data);
  if (kind == "gp" || kind == "gp3" || kind == "ac" || kind == "gy") {
    return ParseVectorRecord(kind, record, ts_us, valid, where, data);
  }
  return ParseSyncRecord(kind, record, ts_us, valid, where, data);
}

// ---- Locating the files ----

struct G2Layout {
  fs::path recording_dir;  // empty when the segment is not inside a recording folder
  std::vector<fs::path> segment_dirs;
};

std::vector<fs::path> NumberedSegments(const fs::path& segments_dir) {
  std::vector<std::pair<int, fs::path>> numbered;
  std::error_code error;
  for (const auto& entry : fs::directory_iterator(segments_dir, error)) {
    int number = 0;
    if (entry.is_directory() && absl::SimpleAtoi(entry.path().filename().string(), &number) &&
        fs::exists(entry.path() / "livedata.json.gz")) {
      numbered.emplace_back(number, entry.path());
    }
  }
  std::sort(numbered.begin(), numbered.end());
  std::vector<fs::path> dirs;
  for (auto& [number, dir] : numbered) dirs.push_back(std::move(dir));
  return dirs;
}

absl::StatusOr<G2Layout> LocateG2(const fs::path& path) {
  G2Layout layout;
  if (fs::is_regular_file(path)) {
    layout.segment_dirs = {path.parent_path()};
  } else if (fs::exists(path / "livedata.json.gz")) {
    layout.segment_dirs = {path};
  } else if (fs::is_directory(path / "segments")) {
    layout.segment_dirs = NumberedSegments(path / "segments");
    layout.recording_dir = path;
  }
  if (layout.segment_dirs.empty()) {
    return absl::NotFoundError(
        absl::StrCat(path.string(),
                     ": not a Tobii Pro Glasses 2 recording: no livedata.json.gz here or in "
                     "segments/<n>/"));
  }
  const fs::path parent = fs::absolute(layout.segment_dirs.front()).parent_path();
  if (layout.recording_dir.empty() && parent.filename() == "segments") {
    layout.recording_dir = parent.parent_path();
  }
  return layout;
}

fs::path LivedataFile(const fs::path& input, const fs::path& segment_dir) {
  return fs::is_regular_file(input) ? input : segment_dir / "livedata.json.gz";
}

// ---- Scene camera calibration (et.tslv.gz) ----

template <typename T>
T ReadLittleEndian(std::string_view bytes, size_t offset) {
  T value;
  std::memcpy(&value, bytes.data() + offset, sizeof(T));
  return value;
}

// The type-300 record: id, location, pad, position[3], rotation[9], focal length[2], skew,
// principal point[2], radial[3], tangential[3], resolution[2] (float32 / int16, little
// endian), as parsed by dcnieho/glassesTools (importing/tobii_G2.py, getCameraFromTSLV).
Camera CameraFromTslvPayload(std::string_view payload) {
  const auto f = [&](int index) { return ReadLittleEndian<float>(payload, 4 + 4 * index); };
  Camera camera;
  camera.model = CameraModelType::kOpenCvRadTan;
  camera.fx = f(12);
  camera.fy = f(13);
  camera.cx = f(15);
  camera.cy = f(16);
  camera.distortion = {f(17), f(18), f(20), f(21), f(19)};  // k1 k2 p1 p2 k3
  camera.width = ReadLittleEndian<int16_t>(payload, 96);
  camera.height = ReadLittleEndian<int16_t>(payload, 98);
  return camera;
}

absl::StatusOr<std::optional<Camera>> ReadG2Calibration(const fs::path& segment_dir) {
  const fs::path path = segment_dir / "et.tslv.gz";
  if (!fs::exists(path)) return std::optional<Camera>();
  A3D_ASSIGN_OR_RETURN(const std::string bytes, ReadGzipFileToString(path));
  size_t offset = 0;
  while (offset + 8 <= bytes.size()) {
    const int16_t type = ReadLittleEndian<int16_t>(bytes, offset);
    const int32_t length = ReadLittleEndian<int32_t>(bytes, offset + 4);
    if (length < 0 || offset + 8 + static_cast<size_t>(length) > bytes.size()) {
      return absl::DataLossError(absl::StrCat(path.string(), ": record at byte ", offset,
                                              ": payload of ", length,
                                              " bytes runs past the end of the file"));
    }
    if (type == kTslvCameraType) {
      if (length < 100) {
        return absl::DataLossError(absl::StrCat(path.string(), ": camera record at byte ", offset,
                                                " has ", length, " bytes, expected 100"));
      }
      Camera camera = CameraFromTslvPayload(std::string_view(bytes).substr(offset + 8, 100));
      A3D_RETURN_IF_ERROR(Annotate(camera.Validate(), path.string() + ": camera record"));
      return std::optional<Camera>(camera);
    }
    offset += 8 + (static_cast<size_t>(length) + 3) / 4 * 4;  // payloads are 4-byte aligned
  }
  return std::optional<Camera>();
}

// ---- Metadata ----

absl::Status ReadG2Metadata(const fs::path& recording_dir, Recording* recording) {
  auto& metadata = recording->metadata;
  const auto read = [&](const char* name) -> absl::StatusOr<Json> {
    const fs::path path = recording_dir / name;
    if (recording_dir.empty() || !fs::exists(path)) return Json();
    return ii::ReadJsonFile(path);
  };
  A3D_ASSIGN_OR_RETURN(const Json rec, read("recording.json"));
  A3D_ASSIGN_OR_RETURN(const Json participant, read("participant.json"));
  A3D_ASSIGN_OR_RETURN(const Json sysinfo, read("sysinfo.json"));
  const Json empty;
  const Json* rec_info = ii::FindMember(rec, "rec_info");
  const Json* pa_info = ii::FindMember(participant, "pa_info");
  const std::vector<std::pair<std::string, const Json*>> fields = {
      {"recording_id", ii::FindMember(rec, "rec_id")},
      {"recording_name", ii::FindMember(rec_info ? *rec_info : empty, "Name")},
      {"recording_created", ii::FindMember(rec, "rec_created")},
      {"recording_length_s", ii::FindMember(rec, "rec_length")},
      {"rec_et_samples", ii::FindMember(rec, "rec_et_samples")},
      {"rec_et_valid_samples", ii::FindMember(rec, "rec_et_valid_samples")},
      {"participant_id", ii::FindMember(participant, "pa_id")},
      {"participant_name", ii::FindMember(pa_info ? *pa_info : empty, "Name")},
      {"glasses_serial", ii::FindMember(sysinfo, "hu_serial")},
      {"recording_unit_serial", ii::FindMember(sysinfo, "ru_serial")},
      {"firmware_version", ii::FindMember(sysinfo, "servicemanager_version")}};
  for (const auto& [key, value] : fields) {
    if (std::string text = ii::ScalarText(value); !text.empty()) metadata[key] = std::move(text);
  }
  const auto serial = metadata.find("glasses_serial");
  recording->device = serial == metadata.end()
                          ? "Tobii Pro Glasses 2"
                          : absl::StrCat("Tobii Pro Glasses 2 ", serial->second);
  return absl::OkStatus();
}

// ---- Assembly ----

EyeSample MakeEyeSample(const G2Eye& part) {
  EyeSample eye;
  eye.valid = part.gaze_direction.has_value();
  if (part.pupil_diameter_mm) eye.pupil_diameter_mm = *part.pupil_diameter_mm;
  eye.gaze_origin_mm = part.pupil_centre_mm;
  eye.gaze_direction = part.gaze_direction;
  return eye;
}

std::vector<GazeSample> MakeGazeSamples(const G2Data& data, const ii::SceneGeometry& scene) {
  std::vector<GazeSample> samples;
  samples.reserve(data.gaze.size());
  for (const G2GazePoint& point : data.gaze) {
    GazeSample sample;
    sample.timestamp_ns = point.ts_us * 1000;
    sample.valid = point.valid;
    if (point.valid) {
      sample.gaze_px =
          ii::NormalizedToPixel(point.gp, scene.width, scene.height, NormalizedYOrigin::kTop);
    }
    if (auto it = data.left_by_gidx.find(point.key); it != data.left_by_gidx.end()) {
      sample.left = MakeEyeSample(it->second);
    }
    if (auto it = data.right_by_gidx.find(point.key); it != data.right_by_gidx.end()) {
      sample.right = MakeEyeSample(it->second);
    }
    samples.push_back(std::move(sample));
  }
  return samples;
}

// Frame k (video time k/fps) on the device clock: ts = vts + (ts - vts) of the first valid
// vts record of the video's segment. The sample's vts records all share one offset.
absl::StatusOr<std::vector<int64_t>> SceneFrameTimestamps(
    const std::vector<std::pair<int64_t, int64_t>>& vts_records, const VideoInfo& video,
    const fs::path& livedata, Recording* recording) {
  if (vts_records.empty()) {
    return absl::FailedPreconditionError(
        absl::StrCat(livedata.string(),
                     ": no valid vts record, so the scene video cannot be placed on the "
                     "device clock"));
  }
  if (video.fps <= 0) {
    return absl::FailedPreconditionError("scene video reports no frame rate");
  }
  const int64_t offset_us = vts_records.front().first - vts_records.front().second;
  recording->metadata["scene_video_offset_us"] = absl::StrCat(offset_us);
  return ii::FrameTimestampsFromRate(video.frame_count, video.fps, offset_us * 1000);
}

std::optional<fs::path> FindG2Video(const G2Layout& layout, const ImportOptions& options) {
  if (options.video_path) return options.video_path;
  for (size_t i = 1; i < layout.segment_dirs.size(); ++i) {
    if (fs::exists(layout.segment_dirs[i] / "fullstream.mp4")) {
      A3D_LOG_WARN("{}: only the first segment's scene video is attached to the recording",
                   layout.segment_dirs[i].string());
    }
  }
  const fs::path video = layout.segment_dirs.front() / "fullstream.mp4";
  if (fs::exists(video)) return video;
  return std::nullopt;
}

absl::StatusOr<G2Data> ParseAllSegments(const fs::path& input, const G2Layout& layout) {
  G2Data data;
  for (const fs::path& segment_dir : layout.segment_dirs) {
    const fs::path livedata = LivedataFile(input, segment_dir);
    A3D_ASSIGN_OR_RETURN(const std::string content, ReadGzipFileToString(livedata));
    data.segment = data.vts_by_segment.size();
    data.vts_by_segment.emplace_back();
    A3D_RETURN_IF_ERROR(ii::ForEachJsonLine(content, livedata.string(),
                                            [&](const std::string& where, const Json& record) {
                                              return ParseRecord(where, record, &data);
                                            }));
  }
  if (data.ignored_records > 0) {
    A3D_LOG_DEBUG("{}: {} livedata records of unused types ignored", input.string(),
                  data.ignored_records);
  }
  return data;
}

}  // namespace

absl::StatusOr<Recording> ImportTobiiGlasses2(const std::filesystem::path& path,
                                              const ImportOptions& options) {
  A3D_ASSIGN_OR_RETURN(const G2Layout layout, LocateG2(path));
  A3D_ASSIGN_OR_RETURN(G2Data data, ParseAllSegments(path, layout));
  A3D_ASSIGN_OR_RETURN(const std::optional<Camera> device_camera,
                       ReadG2Calibration(layout.segment_dirs.front()));
  A3D_ASSIGN_OR_RETURN(const ii::SceneGeometry scene,
                       ii::ResolveSceneGeometry(FindG2Video(layout, options), options,
                                                device_camera, kG2SceneSize, path.string()));
  Recording recording;
  recording.source_format = "tobii_g2";
  A3D_RETURN_IF_ERROR(ReadG2Metadata(layout.recording_dir, &recording));
  recording.metadata["segments"] = absl::StrCat(layout.segment_dirs.size());
  ii::AssignSceneCamera(options, device_camera, scene, &recording);
  recording.gaze = MakeGazeSamples(data, scene);
  if (scene.video) {
    A3D_ASSIGN_OR_RETURN(
        recording.scene_video.frame_timestamps_ns,
        SceneFrameTimestamps(data.vts_by_segment.front(), *scene.video,
                             LivedataFile(path, layout.segment_dirs.front()), &recording));
  }
  for (ExtraStream* stream : {&data.accelerometer, &data.gyroscope, &data.gaze_point_3d}) {
    ii::AddStreamIfNotEmpty(std::move(*stream), &recording);
  }
  recording.events = std::move(data.events);
  return ii::FinishRecording(scene, path.string(), std::move(recording));
}

}  // namespace a3d

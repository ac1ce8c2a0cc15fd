// Tobii Pro Glasses 3: the recording folder as the glasses write it to the SD card.
//   recording.g3     JSON: name, created, duration, meta-folder, gaze/scenecamera/imu/events
//                    file names, scenecamera.camera-calibration
//   gazedata.gz      newline-delimited JSON, {"type":"gaze","timestamp":s,"data":{...}}
//   scenevideo.mp4   scene video (timestamps are seconds from its start)
//   imudata.gz, eventdata.gz   optional, same record layout
//   <meta-folder>/participant, RuVersion, HuSerial, RuSerial   optional metadata
// Field names follow Tobii's Glasses 3 developer guide as read by dcnieho/glassesTools
// (importing/tobii_G3.py) and dcnieho/GlassesViewer (readG3DataFiles.m).

#include <map>

#include "absl/strings/ascii.h"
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

// The G3 scene camera image when neither the video nor a calibration gives the size.
constexpr std::pair<int, int> kG3SceneSize{1920, 1080};
constexpr char kCalibrationField[] = "scenecamera.camera-calibration";

struct G3Files {
  Json info;  // recording.g3, empty object when absent
  fs::path gaze;
  std::optional<fs::path> scene_video;
  std::optional<fs::path> imu;
  std::optional<fs::path> events;
  std::optional<fs::path> meta_dir;
};

// `info.<section>.file` relative to `dir`, or `default_name`.
fs::path SectionFile(const fs::path& dir, const Json& info, const char* section,
                     const char* default_name) {
  const Json* entry = ii::FindMember(info, section);
  const std::string name = entry ? ii::StringMember(*entry, "file") : "";
  return dir / (name.empty() ? default_name : name);
}

std::optional<fs::path> IfExists(const fs::path& path) {
  return fs::exists(path) ? std::optional<fs::path>(path) : std::nullopt;
}

absl::StatusOr<G3Files> LocateG3(const fs::path& dir, const ImportOptions& options) {
  if (!fs::is_directory(dir)) {
    return absl::NotFoundError(
        absl::StrCat(dir.string(), ": not a Tobii Pro Glasses 3 recording folder"));
  }
  G3Files files;
  files.info = Json::object();
  if (fs::exists(dir / "recording.g3")) {
    A3D_ASSIGN_OR_RETURN(files.info, ii::ReadJsonFile(dir / "recording.g3"));
  }
  files.gaze = SectionFile(dir, files.info, "gaze", "gazedata.gz");
  A3D_RETURN_IF_ERROR(CheckExists(files.gaze, "Tobii Pro Glasses 3 gaze data"));
  files.scene_video = options.video_path
                          ? options.video_path
                          : IfExists(SectionFile(dir, files.info, "scenecamera", "scenevideo.mp4"));
  files.imu = IfExists(SectionFile(dir, files.info, "imu", "imudata.gz"));
  files.events = IfExists(SectionFile(dir, files.info, "events", "eventdata.gz"));
  const std::string meta = ii::StringMember(files.info, "meta-folder");
  files.meta_dir = IfExists(dir / (meta.empty() ? "meta" : meta));
  return files;
}

// ---- Scene camera ----

absl::StatusOr<std::optional<Camera>> ReadG3Calibration(const G3Files& files,
                                                        const fs::path& info_path) {
  const Json* scene = ii::FindMember(files.info, "scenecamera");
  const Json* calibration = scene ? ii::FindMember(*scene, "camera-calibration") : nullptr;
  if (calibration == nullptr) return std::optional<Camera>();
  const std::string where = info_path.string();
  const auto numbers = [&](const char* key, int count) {
    return ii::ReadNumbersMember(*calibration, key, count, where, kCalibrationField);
  };
  A3D_ASSIGN_OR_RETURN(const Eigen::VectorXd focal, numbers("focal-length", 2));
  A3D_ASSIGN_OR_RETURN(const Eigen::VectorXd principal, numbers("principal-point", 2));
  A3D_ASSIGN_OR_RETURN(const Eigen::VectorXd radial, numbers("radial-distortion", 3));
  A3D_ASSIGN_OR_RETURN(const Eigen::VectorXd tangential, numbers("tangential-distortion", 2));
  A3D_ASSIGN_OR_RETURN(const Eigen::VectorXd resolution, numbers("resolution", 2));
  Camera camera;
  camera.model = CameraModelType::kOpenCvRadTan;
  camera.width = static_cast<int>(resolution[0]);
  camera.height = static_cast<int>(resolution[1]);
  camera.fx = focal[0];
  camera.fy = focal[1];
  camera.cx = principal[0];
  camera.cy = principal[1];
  camera.distortion = {radial[0], radial[1], tangential[0], tangential[1], radial[2]};
  if (const Json* skew = ii::FindMember(*calibration, "skew");
      skew && skew->is_number() && skew->get<double>() != 0.0) {
    A3D_LOG_WARN("{}: scene camera skew {} is ignored (the camera model has none)", where,
                 skew->get<double>());
  }
  A3D_RETURN_IF_ERROR(Annotate(camera.Validate(), absl::StrCat(where, ": ", kCalibrationField)));
  return std::optional<Camera>(camera);
}

// ---- Gaze ----

struct G3Gaze {
  std::vector<GazeSample> samples;
  ExtraStream gaze_point_3d = ii::GazePoint3dStream();
  ii::MonotonicCheck check{"timestamp"};
  int64_t ignored_records = 0;
};

// Reads an optional 3-vector member; NaN in it is an error since the record holds it.
absl::StatusOr<std::optional<Eigen::Vector3d>> OptionalVector3(const Json& object, const char* key,
                                                               const std::string& where,
                                                               const std::string& prefix) {
  if (ii::FindMember(object, key) == nullptr) return std::optional<Eigen::Vector3d>();
  A3D_ASSIGN_OR_RETURN(const Eigen::VectorXd v,
                       ii::ReadNumbersMember(object, key, 3, where, prefix));
  A3D_RETURN_IF_ERROR(ii::CheckFinite({v[0], v[1], v[2]}, where, absl::StrCat(prefix, ".", key)));
  return std::optional<Eigen::Vector3d>(Eigen::Vector3d(v));
}

absl::StatusOr<std::optional<EyeSample>> ParseG3Eye(const Json& data, const char* key,
                                                    const std::string& where) {
  const Json* eye_json = ii::FindMember(data, key);
  if (eye_json == nullptr) return std::optional<EyeSample>();
  const std::string prefix = absl::StrCat("data.", key);
  EyeSample eye;
  A3D_ASSIGN_OR_RETURN(eye.gaze_origin_mm, OptionalVector3(*eye_json, "gazeorigin", where, prefix));
  A3D_ASSIGN_OR_RETURN(eye.gaze_direction,
                       OptionalVector3(*eye_json, "gazedirection", where, prefix));
  if (ii::FindMember(*eye_json, "pupildiameter") != nullptr) {
    A3D_ASSIGN_OR_RETURN(eye.pupil_diameter_mm,
                         ii::ReadNumberMember(*eye_json, "pupildiameter", where, prefix));
    A3D_RETURN_IF_ERROR(ii::CheckFinite({eye.pupil_diameter_mm}, where, prefix + ".pupildiameter"));
  }
  eye.valid = eye.gaze_direction.has_value();
  return std::optional<EyeSample>(eye);
}

absl::Status ParseGazeRecord(const std::string& where, const Json& record,
                             const ii::SceneGeometry& scene, G3Gaze* gaze) {
  if (ii::StringMember(record, "type") != "gaze") {
    ++gaze->ignored_records;
    return absl::OkStatus();
  }
  A3D_ASSIGN_OR_RETURN(const double t_s, ii::ReadNumberMember(record, "timestamp", where));
  GazeSample sample;
  A3D_ASSIGN_OR_RETURN(sample.timestamp_ns,
                       ii::TimestampToNs(t_s, TimestampUnit::kSeconds, where, "timestamp"));
  A3D_RETURN_IF_ERROR(gaze->check.Check(t_s, where));
  A3D_ASSIGN_OR_RETURN(const Json* data, ii::RequireMember(record, "data", where));
  // A sample without gaze2d is invalid (the glasses write "data":{} when tracking is lost).
  sample.valid = ii::FindMember(*data, "gaze2d") != nullptr;
  if (sample.valid) {
    A3D_ASSIGN_OR_RETURN(const Eigen::VectorXd g,
                         ii::ReadNumbersMember(*data, "gaze2d", 2, where, "data"));
    A3D_RETURN_IF_ERROR(ii::CheckFinite({g[0], g[1]}, where, "data.gaze2d"));
    sample.gaze_px = ii::NormalizedToPixel(g, scene.width, scene.height, NormalizedYOrigin::kTop);
  }
  A3D_ASSIGN_OR_RETURN(const std::optional<Eigen::Vector3d> gaze3d,
                       OptionalVector3(*data, "gaze3d", where, "data"));
  if (gaze3d) {
    ii::AppendStreamRow(sample.timestamp_ns, {gaze3d->x(), gaze3d->y(), gaze3d->z()},
                        &gaze->gaze_point_3d);
  }
  A3D_ASSIGN_OR_RETURN(sample.left, ParseG3Eye(*data, "eyeleft", where));
  A3D_ASSIGN_OR_RETURN(sample.right, ParseG3Eye(*data, "eyeright", where));
  gaze->samples.push_back(std::move(sample));
  return absl::OkStatus();
}

// ---- IMU and events ----

struct G3Imu {
  struct Sensor {
    const char* key;
    ExtraStream stream;
    ii::MonotonicCheck check;
  };
  std::vector<Sensor> sensors = {
      {"accelerometer", ii::AccelerometerStream(), ii::MonotonicCheck("accelerometer timestamp")},
      {"gyroscope", ii::GyroscopeStream(), ii::MonotonicCheck("gyroscope timestamp")},
      {"magnetometer", ii::MakeStream("magnetometer", {"mag_x_uT", "mag_y_uT", "mag_z_uT"}),
       ii::MonotonicCheck("magnetometer timestamp")}};
};

absl::Status ParseImuRecord(const std::string& where, const Json& record, G3Imu* imu) {
  if (ii::StringMember(record, "type") != "imu") return absl::OkStatus();
  A3D_ASSIGN_OR_RETURN(const double t_s, ii::ReadNumberMember(record, "timestamp", where));
  A3D_ASSIGN_OR_RETURN(const int64_t t_ns,
                       ii::TimestampToNs(t_s, TimestampUnit::kSeconds, where, "timestamp"));
  A3D_ASSIGN_OR_RETURN(const Json* data, ii::RequireMember(record, "data", where));
  for (G3Imu::Sensor& sensor : imu->sensors) {
    if (ii::FindMember(*data, sensor.key) == nullptr) continue;
    A3D_RETURN_IF_ERROR(sensor.check.Check(t_s, where));
    A3D_ASSIGN_OR_RETURN(const Eigen::VectorXd v,
                         ii::ReadNumbersMember(*data, sensor.key, 3, where, "data"));
    A3D_RETURN_IF_ERROR(
        ii::CheckFinite({v[0], v[1], v[2]}, where, absl::StrCat("data.", sensor.key)));
    ii::AppendStreamRow(t_ns, {v[0], v[1], v[2]}, &sensor.stream);
  }
  return absl::OkStatus();
}

// "syncport" records become sync_port events ("out 1"), "event" records (API events) markers.
absl::Status ParseEventRecord(const std::string& where, const Json& record,
                              std::vector<RecordingEvent>* events) {
  const std::string type = ii::StringMember(record, "type");
  if (type != "syncport" && type != "event") return absl::OkStatus();
  A3D_ASSIGN_OR_RETURN(const double t_s, ii::ReadNumberMember(record, "timestamp", where));
  A3D_ASSIGN_OR_RETURN(const int64_t t_ns,
                       ii::TimestampToNs(t_s, TimestampUnit::kSeconds, where, "timestamp"));
  const Json empty = Json::object();
  const Json* data = ii::FindMember(record, "data");
  if (data == nullptr) data = &empty;
  std::string label;
  if (type == "syncport") {
    const Json* value = ii::FindMember(*data, "value");
    label = absl::StrCat(ii::StringMember(*data, "direction"), " ", value ? value->dump() : "");
  } else {
    const Json* object = ii::FindMember(*data, "object");
    label = ii::StringMember(*data, "tag");
    if (object && !object->is_null()) absl::StrAppend(&label, " ", object->dump());
  }
  events->push_back({type == "syncport" ? "sync_port" : "marker", t_ns, t_ns, label});
  return absl::OkStatus();
}

template <typename Visitor>
absl::Status ReadRecords(const fs::path& path, Visitor visit) {
  A3D_ASSIGN_OR_RETURN(const std::string content, ReadGzipFileToString(path));
  return ii::ForEachJsonLine(content, path.string(), visit);
}

// ---- Metadata ----

absl::Status ReadG3Metadata(const G3Files& files, Recording* recording) {
  auto& metadata = recording->metadata;
  for (const char* key : {"uuid", "name", "created", "duration"}) {
    if (std::string text = ii::ScalarText(ii::FindMember(files.info, key)); !text.empty()) {
      metadata[key == std::string("duration") ? "duration_s" : key] = std::move(text);
    }
  }
  recording->device = "Tobii Pro Glasses 3";
  if (!files.meta_dir) return absl::OkStatus();
  for (const char* name : {"RuVersion", "HuSerial", "RuSerial"}) {
    if (!fs::exists(*files.meta_dir / name)) continue;
    A3D_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(*files.meta_dir / name));
    metadata[name] = std::string(absl::StripAsciiWhitespace(text));
  }
  if (metadata.count("HuSerial")) absl::StrAppend(&recording->device, " ", metadata["HuSerial"]);
  if (fs::exists(*files.meta_dir / "participant")) {
    A3D_ASSIGN_OR_RETURN(const Json participant, ii::ReadJsonFile(*files.meta_dir / "participant"));
    if (std::string name = ii::StringMember(participant, "name"); !name.empty()) {
      metadata["participant_name"] = name;
    }
  }
  return absl::OkStatus();
}

absl::Status ReadG3Streams(const G3Files& files, Recording* recording) {
  if (files.imu) {
    G3Imu imu;
    A3D_RETURN_IF_ERROR(ReadRecords(*files.imu, [&](const std::string& where, const Json& record) {
      return ParseImuRecord(where, record, &imu);
    }));
    for (G3Imu::Sensor& sensor : imu.sensors) {
      ii::AddStreamIfNotEmpty(std::move(sensor.stream), recording);
    }
  }
  if (files.events) {
    A3D_RETURN_IF_ERROR(
        ReadRecords(*files.events, [&](const std::string& where, const Json& record) {
          return ParseEventRecord(where, record, &recording->events);
        }));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<Recording> ImportTobiiGlasses3(const std::filesystem::path& dir,
                                              const ImportOptions& options) {
  A3D_ASSIGN_OR_RETURN(const G3Files files, LocateG3(dir, options));
  A3D_ASSIGN_OR_RETURN(const std::optional<Camera> device_camera,
                       ReadG3Calibration(files, dir / "recording.g3"));
  A3D_ASSIGN_OR_RETURN(const ii::SceneGeometry scene,
                       ii::ResolveSceneGeometry(files.scene_video, options, device_camera,
                                                kG3SceneSize, dir.string()));
  G3Gaze gaze;
  A3D_RETURN_IF_ERROR(ReadRecords(files.gaze, [&](const std::string& where, const Json& record) {
    return ParseGazeRecord(where, record, scene, &gaze);
  }));
  Recording recording;
  recording.source_format = "tobii_g3";
  recording.gaze = std::move(gaze.samples);
  ii::AddStreamIfNotEmpty(std::move(gaze.gaze_point_3d), &recording);
  A3D_RETURN_IF_ERROR(ReadG3Streams(files, &recording));
  A3D_RETURN_IF_ERROR(ReadG3Metadata(files, &recording));
  ii::AssignSceneCamera(options, device_camera, scene, &recording);
  if (scene.video) {
    // Gaze timestamps count from the scene video's start (t = 0 at its first frame).
    recording.scene_video.frame_timestamps_ns =
        ii::FrameTimestampsFromRate(scene.video->frame_count, scene.video->fps, 0);
  }
  return ii::FinishRecording(scene, dir.string(), std::move(recording));
}

}  // namespace a3d

// WriteModel / ReadModel: the model folder described in model.h and docs/formats.md.
//
// keyframes.bin and landmarks.bin are written byte by byte as little-endian through the
// ByteWriter / ByteReader below rather than by dumping structs, so the files do not depend
// on padding or on the host's byte order. One validation (FindModelIssue) guards both ends:
// WriteModel refuses an inconsistent model before touching the disk, and ReadModel reports
// a folder whose files decode but contradict each other as DataLoss naming the record.

#include <bit>
#include <cmath>
#include <cstring>
#include <optional>
#include <string_view>
#include <system_error>

#include "absl/strings/str_cat.h"
#include "core/scan/camera_json.h"
#include "core/scan/tum_format.h"
#include "core/slam/model.h"
#include "core/util/byte_buffer.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d::slam {
namespace fs = std::filesystem;
namespace {

using Json = nlohmann::json;
using OrderedJson = nlohmann::ordered_json;

constexpr std::string_view kFormatName = "attention3d-model";
constexpr int kFormatVersion = 1;
constexpr uint32_t kBinaryVersion = 1;
constexpr std::string_view kKeyframesMagic = "A3DKFRM1";
constexpr std::string_view kLandmarksMagic = "A3DLMRK1";
constexpr size_t kDescriptorBytes = 128;

constexpr std::string_view kModelJsonName = "model.json";
constexpr std::string_view kKeyframesName = "keyframes.bin";
constexpr std::string_view kLandmarksName = "landmarks.bin";
constexpr std::string_view kVocabularyName = "vocabulary.bin";
constexpr std::string_view kDatabaseName = "database.bin";
constexpr std::string_view kTrajectoryName = "trajectory.txt";
constexpr std::string_view kKeyframeTrajectoryName = "keyframes.txt";

// Record sizes in bytes, for bounding reservations by what the file can actually hold.
constexpr size_t kKeypointRecordBytes = 8 * 4;
constexpr size_t kKeyframeMinBytes = 4 + 4 + 8 + 7 * 8 + 4;
constexpr size_t kLandmarkMinBytes = 4 + 3 * 8 + kDescriptorBytes + 4;
constexpr size_t kObservationBytes = 2 * 4;

std::string PathIn(const fs::path& dir, std::string_view name) { return (dir / name).string(); }

absl::Status Truncated(std::string_view file, std::string_view where) {
  return absl::DataLossError(absl::StrCat(ToAbsl(file), ": truncated in ", ToAbsl(where)));
}

// Magic, version and record count; DataLoss naming the file when they are not ours.
absl::StatusOr<uint32_t> ReadHeader(ByteReader& reader, std::string_view file,
                                    std::string_view magic) {
  const std::string_view found = reader.Text(magic.size());
  const uint32_t version = reader.U32();
  const uint32_t count = reader.U32();
  if (reader.failed()) return Truncated(file, "the header");
  if (found != magic) {
    return absl::DataLossError(absl::StrCat(ToAbsl(file), ": bad magic (expected '", ToAbsl(magic),
                                            "'): not this kind of file"));
  }
  if (version != kBinaryVersion) {
    return absl::DataLossError(absl::StrCat(ToAbsl(file), ": unsupported version ", version,
                                            " (this build reads version ", kBinaryVersion, ")"));
  }
  return count;
}

absl::Status CheckFullyRead(const ByteReader& reader, std::string_view file) {
  if (reader.remaining() == 0) return absl::OkStatus();
  return absl::DataLossError(absl::StrCat(ToAbsl(file), ": ", reader.remaining(),
                                          " unexpected bytes after the last record"));
}

void PutPose(ByteWriter& writer, const Rigid3d& pose) {
  const Eigen::Quaterniond& q = pose.rotation;
  for (double value : {q.w(), q.x(), q.y(), q.z()}) writer.F64(value);
  for (int i = 0; i < 3; ++i) writer.F64(pose.translation[i]);
}

Rigid3d GetPose(ByteReader& reader) {
  Rigid3d pose;
  // Members set directly, not through the normalising constructor: the bits written come
  // back (validation checks the norm).
  const double w = reader.F64(), x = reader.F64(), y = reader.F64(), z = reader.F64();
  pose.rotation = Eigen::Quaterniond(w, x, y, z);
  for (int i = 0; i < 3; ++i) pose.translation[i] = reader.F64();
  return pose;
}

// ---------------------------------------------------------------------------------------
// keyframes.bin

void PutKeypoint(ByteWriter& writer, const features::Keypoint& keypoint, int landmark) {
  writer.F32(keypoint.pixel.x());
  writer.F32(keypoint.pixel.y());
  writer.F32(keypoint.size);
  writer.F32(keypoint.angle_deg);
  writer.F32(keypoint.response);
  writer.I32(keypoint.octave);
  writer.F32(keypoint.depth_m);
  writer.I32(landmark);
}

void PutKeyframe(ByteWriter& writer, const Keyframe& keyframe) {
  writer.I32(keyframe.id);
  writer.I32(keyframe.frame_index);
  writer.I64(keyframe.timestamp_ns);
  PutPose(writer, keyframe.world_from_camera);
  writer.U32(static_cast<uint32_t>(keyframe.keypoints.size()));
  for (size_t k = 0; k < keyframe.keypoints.size(); ++k) {
    PutKeypoint(writer, keyframe.keypoints[k], keyframe.landmark_of_keypoint[k]);
  }
  writer.Bytes(keyframe.descriptors.data(), keyframe.keypoints.size() * kDescriptorBytes);
}

std::string EncodeKeyframes(const std::vector<Keyframe>& keyframes) {
  ByteWriter writer;
  writer.Text(kKeyframesMagic);
  writer.U32(kBinaryVersion);
  writer.U32(static_cast<uint32_t>(keyframes.size()));
  for (const Keyframe& keyframe : keyframes) PutKeyframe(writer, keyframe);
  return writer.Take();
}

void GetKeypoint(ByteReader& reader, features::Keypoint* keypoint, int* landmark) {
  keypoint->pixel.x() = reader.F32();
  keypoint->pixel.y() = reader.F32();
  keypoint->size = reader.F32();
  keypoint->angle_deg = reader.F32();
  keypoint->response = reader.F32();
  keypoint->octave = reader.I32();
  keypoint->depth_m = reader.F32();
  *landmark = reader.I32();
}

absl::Status GetKeypoints(ByteReader& reader, std::string_view file, int index,
                          Keyframe* keyframe) {
  const uint32_t count = reader.U32();
  if (reader.failed()) return Truncated(file, absl::StrCat("keyframe ", index, " (header)"));
  // A corrupt count must not allocate more than the file could hold.
  const size_t reserve = std::min<size_t>(count, reader.remaining() / kKeypointRecordBytes);
  keyframe->keypoints.reserve(reserve);
  keyframe->landmark_of_keypoint.reserve(reserve);
  for (uint32_t k = 0; k < count; ++k) {
    features::Keypoint keypoint;
    int landmark = -1;
    GetKeypoint(reader, &keypoint, &landmark);
    if (reader.failed()) {
      return Truncated(file, absl::StrCat("keyframe ", index, " (keypoint ", k, ")"));
    }
    keyframe->keypoints.push_back(keypoint);
    keyframe->landmark_of_keypoint.push_back(landmark);
  }
  if (reader.remaining() < static_cast<size_t>(count) * kDescriptorBytes) {
    return Truncated(file, absl::StrCat("keyframe ", index, " (descriptors)"));
  }
  keyframe->descriptors.resize(count, 128);
  reader.Bytes(keyframe->descriptors.data(), static_cast<size_t>(count) * kDescriptorBytes);
  return absl::OkStatus();
}

absl::StatusOr<Keyframe> GetKeyframe(ByteReader& reader, std::string_view file, int index) {
  Keyframe keyframe;
  keyframe.id = reader.I32();
  keyframe.frame_index = reader.I32();
  keyframe.timestamp_ns = reader.I64();
  keyframe.world_from_camera = GetPose(reader);
  if (reader.failed()) return Truncated(file, absl::StrCat("keyframe ", index, " (header)"));
  A3D_RETURN_IF_ERROR(GetKeypoints(reader, file, index, &keyframe));
  return keyframe;
}

absl::StatusOr<std::vector<Keyframe>> DecodeKeyframes(std::string_view data,
                                                      std::string_view file) {
  ByteReader reader(data);
  A3D_ASSIGN_OR_RETURN(const uint32_t count, ReadHeader(reader, file, kKeyframesMagic));
  std::vector<Keyframe> keyframes;
  keyframes.reserve(std::min<size_t>(count, reader.remaining() / kKeyframeMinBytes));
  for (uint32_t i = 0; i < count; ++i) {
    A3D_ASSIGN_OR_RETURN(Keyframe keyframe, GetKeyframe(reader, file, static_cast<int>(i)));
    keyframes.push_back(std::move(keyframe));
  }
  A3D_RETURN_IF_ERROR(CheckFullyRead(reader, file));
  return keyframes;
}

// ---------------------------------------------------------------------------------------
// landmarks.bin

void PutLandmark(ByteWriter& writer, const Landmark& landmark) {
  writer.I32(landmark.id);
  for (int i = 0; i < 3; ++i) writer.F64(landmark.position_world[i]);
  writer.Bytes(landmark.descriptor.data(), landmark.descriptor.size());
  writer.U32(static_cast<uint32_t>(landmark.observations.size()));
  for (const LandmarkObservation& observation : landmark.observations) {
    writer.I32(observation.keyframe);
    writer.I32(observation.keypoint);
  }
}

std::string EncodeLandmarks(const std::vector<Landmark>& landmarks) {
  ByteWriter writer;
  writer.Text(kLandmarksMagic);
  writer.U32(kBinaryVersion);
  writer.U32(static_cast<uint32_t>(landmarks.size()));
  for (const Landmark& landmark : landmarks) PutLandmark(writer, landmark);
  return writer.Take();
}

absl::StatusOr<Landmark> GetLandmark(ByteReader& reader, std::string_view file, int index) {
  Landmark landmark;
  landmark.id = reader.I32();
  for (int i = 0; i < 3; ++i) landmark.position_world[i] = reader.F64();
  reader.Bytes(landmark.descriptor.data(), landmark.descriptor.size());
  const uint32_t count = reader.U32();
  if (reader.failed()) return Truncated(file, absl::StrCat("landmark ", index, " (header)"));
  landmark.observations.reserve(std::min<size_t>(count, reader.remaining() / kObservationBytes));
  for (uint32_t k = 0; k < count; ++k) {
    LandmarkObservation observation;
    observation.keyframe = reader.I32();
    observation.keypoint = reader.I32();
    if (reader.failed()) {
      return Truncated(file, absl::StrCat("landmark ", index, " (observation ", k, ")"));
    }
    landmark.observations.push_back(observation);
  }
  return landmark;
}

absl::StatusOr<std::vector<Landmark>> DecodeLandmarks(std::string_view data,
                                                      std::string_view file) {
  ByteReader reader(data);
  A3D_ASSIGN_OR_RETURN(const uint32_t count, ReadHeader(reader, file, kLandmarksMagic));
  std::vector<Landmark> landmarks;
  landmarks.reserve(std::min<size_t>(count, reader.remaining() / kLandmarkMinBytes));
  for (uint32_t i = 0; i < count; ++i) {
    A3D_ASSIGN_OR_RETURN(Landmark landmark, GetLandmark(reader, file, static_cast<int>(i)));
    landmarks.push_back(std::move(landmark));
  }
  A3D_RETURN_IF_ERROR(CheckFullyRead(reader, file));
  return landmarks;
}

// ---------------------------------------------------------------------------------------
// Validation shared by WriteModel and ReadModel. Messages name the record ("landmark 7
// observation 2: ..."); the caller adds the folder or file.

absl::Status Invalid(std::string_view where, std::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(ToAbsl(where), ": ", ToAbsl(what)));
}

// Finite, with a unit quaternion (a non-unit one would not survive the TUM text files).
absl::Status CheckPose(const Rigid3d& pose, std::string_view where) {
  const Eigen::Vector4d& q = pose.rotation.coeffs();
  if (!q.allFinite() || !pose.translation.allFinite()) {
    return Invalid(where, "world_from_camera has a non-finite value");
  }
  if (std::abs(q.norm() - 1.0) > 1e-6) {
    return Invalid(where, absl::StrCat("world_from_camera quaternion has norm ", q.norm()));
  }
  return absl::OkStatus();
}

absl::Status CheckKeyframeSizes(const Keyframe& keyframe, std::string_view where) {
  const size_t count = keyframe.keypoints.size();
  if (static_cast<size_t>(keyframe.descriptors.rows()) != count) {
    return Invalid(where, absl::StrCat(count, " keypoints but ", keyframe.descriptors.rows(),
                                       " descriptor rows"));
  }
  if (keyframe.landmark_of_keypoint.size() != count) {
    return Invalid(where,
                   absl::StrCat(count, " keypoints but ", keyframe.landmark_of_keypoint.size(),
                                " landmark_of_keypoint entries"));
  }
  return absl::OkStatus();
}

absl::Status CheckKeyframe(const Keyframe& keyframe, int index, size_t num_landmarks) {
  const std::string where = absl::StrCat("keyframe ", index);
  if (keyframe.id != index) return Invalid(where, absl::StrCat("id is ", keyframe.id));
  A3D_RETURN_IF_ERROR(CheckPose(keyframe.world_from_camera, where));
  A3D_RETURN_IF_ERROR(CheckKeyframeSizes(keyframe, where));
  for (size_t k = 0; k < keyframe.landmark_of_keypoint.size(); ++k) {
    const int landmark = keyframe.landmark_of_keypoint[k];
    if (landmark < -1 || landmark >= static_cast<int64_t>(num_landmarks)) {
      return Invalid(
          absl::StrCat(where, " keypoint ", k),
          absl::StrCat("landmark_of_keypoint ", landmark, " is outside [-1, ", num_landmarks, ")"));
    }
  }
  return absl::OkStatus();
}

// Keyframes are in time order, which keyframes.txt (TUM: strictly increasing) relies on.
absl::Status CheckKeyframes(const Model& model) {
  for (size_t i = 0; i < model.keyframes.size(); ++i) {
    const Keyframe& keyframe = model.keyframes[i];
    A3D_RETURN_IF_ERROR(CheckKeyframe(keyframe, static_cast<int>(i), model.landmarks.size()));
    if (i > 0 && keyframe.timestamp_ns <= model.keyframes[i - 1].timestamp_ns) {
      return Invalid(absl::StrCat("keyframe ", i),
                     absl::StrCat("timestamp_ns ", keyframe.timestamp_ns, " is not after keyframe ",
                                  i - 1, "'s ", model.keyframes[i - 1].timestamp_ns));
    }
  }
  return absl::OkStatus();
}

// Per keyframe and keypoint: whether some landmark lists it as an observation.
using ObservedFlags = std::vector<std::vector<bool>>;

absl::Status CheckObservation(const Model& model, const Landmark& landmark, size_t index,
                              ObservedFlags* observed) {
  const LandmarkObservation& observation = landmark.observations[index];
  const std::string where = absl::StrCat("landmark ", landmark.id, " observation ", index);
  if (observation.keyframe < 0 ||
      observation.keyframe >= static_cast<int64_t>(model.keyframes.size())) {
    return Invalid(where, absl::StrCat("keyframe ", observation.keyframe, " is outside [0, ",
                                       model.keyframes.size(), ")"));
  }
  const Keyframe& keyframe = model.keyframes[observation.keyframe];
  if (observation.keypoint < 0 ||
      observation.keypoint >= static_cast<int64_t>(keyframe.keypoints.size())) {
    return Invalid(where,
                   absl::StrCat("keypoint ", observation.keypoint, " is outside [0, ",
                                keyframe.keypoints.size(), ") of keyframe ", observation.keyframe));
  }
  const int owner = keyframe.landmark_of_keypoint[observation.keypoint];
  if (owner != landmark.id) {
    return Invalid(
        where, absl::StrCat("keyframe ", observation.keyframe, " keypoint ", observation.keypoint,
                            " has landmark_of_keypoint ", owner, ", not ", landmark.id));
  }
  std::vector<bool>::reference flag = (*observed)[observation.keyframe][observation.keypoint];
  if (flag) return Invalid(where, "duplicate observation");
  flag = true;
  return absl::OkStatus();
}

// The reverse direction: every keypoint that names a landmark is listed by it.
absl::Status CheckEveryAssignmentObserved(const Model& model, const ObservedFlags& observed) {
  for (size_t i = 0; i < model.keyframes.size(); ++i) {
    const std::vector<int>& landmark_of_keypoint = model.keyframes[i].landmark_of_keypoint;
    for (size_t k = 0; k < landmark_of_keypoint.size(); ++k) {
      if (landmark_of_keypoint[k] >= 0 && !observed[i][k]) {
        return Invalid(
            absl::StrCat("keyframe ", i, " keypoint ", k),
            absl::StrCat("landmark_of_keypoint is ", landmark_of_keypoint[k], " but landmark ",
                         landmark_of_keypoint[k], " does not list this observation"));
      }
    }
  }
  return absl::OkStatus();
}

// Assumes CheckKeyframes passed (keypoint and landmark_of_keypoint sizes agree).
absl::Status CheckLandmarks(const Model& model) {
  ObservedFlags observed;
  for (const Keyframe& keyframe : model.keyframes) observed.emplace_back(keyframe.keypoints.size());
  for (size_t i = 0; i < model.landmarks.size(); ++i) {
    const Landmark& landmark = model.landmarks[i];
    const std::string where = absl::StrCat("landmark ", i);
    if (landmark.id != static_cast<int64_t>(i)) {
      return Invalid(where, absl::StrCat("id is ", landmark.id));
    }
    if (!landmark.position_world.allFinite()) return Invalid(where, "non-finite position_world");
    for (size_t k = 0; k < landmark.observations.size(); ++k) {
      A3D_RETURN_IF_ERROR(CheckObservation(model, landmark, k, &observed));
    }
  }
  return CheckEveryAssignmentObserved(model, observed);
}

absl::Status CheckTrajectory(const Model& model) {
  for (size_t i = 0; i < model.trajectory.size(); ++i) {
    const std::string where = absl::StrCat("trajectory pose ", i);
    A3D_RETURN_IF_ERROR(CheckPose(model.trajectory[i].world_from_camera, where));
    if (i > 0 && model.trajectory[i].timestamp_ns <= model.trajectory[i - 1].timestamp_ns) {
      return Invalid(where,
                     "timestamp_ns is not after the previous pose's (TUM needs strictly "
                     "increasing timestamps)");
    }
  }
  return absl::OkStatus();
}

absl::Status CheckBow(const features::BowVector& bow, int keyframe, int num_words) {
  for (const auto& [word, weight] : bow) {
    if (word >= static_cast<uint32_t>(num_words) || !std::isfinite(weight)) {
      return Invalid(absl::StrCat("database image ", keyframe),
                     absl::StrCat("word ", word, " (weight ", weight, ") outside the ", num_words,
                                  "-word vocabulary or not finite"));
    }
  }
  return absl::OkStatus();
}

// Image ids are keyframe ids; an index without a vocabulary cannot be queried.
absl::Status CheckDatabase(const Model& model) {
  if (model.vocabulary.empty() && model.database.size() > 0) {
    return Invalid("database",
                   absl::StrCat(model.database.size(), " images but the vocabulary is empty"));
  }
  int found = 0;
  for (const Keyframe& keyframe : model.keyframes) {
    const features::BowVector* bow = model.database.Get(keyframe.id);
    if (bow == nullptr) continue;
    ++found;
    A3D_RETURN_IF_ERROR(CheckBow(*bow, keyframe.id, model.vocabulary.num_words()));
  }
  if (found != model.database.size()) {
    return Invalid("database",
                   absl::StrCat(model.database.size() - found, " image ids are not keyframe ids"));
  }
  return absl::OkStatus();
}

absl::Status CheckCamera(const Model& model) {
  const absl::Status valid = model.camera.Validate();
  return valid.ok() ? valid : Invalid("camera", ToStd(valid.message()));
}

struct ModelIssue {
  std::string_view file;  // where ReadModel found the record
  absl::Status status;
};

std::optional<ModelIssue> FindModelIssue(const Model& model) {
  using Check = absl::Status (*)(const Model&);
  static constexpr std::pair<std::string_view, Check> kChecks[] = {
      {kModelJsonName, CheckCamera},    {kKeyframesName, CheckKeyframes},
      {kLandmarksName, CheckLandmarks}, {kTrajectoryName, CheckTrajectory},
      {kDatabaseName, CheckDatabase},
  };
  for (const auto& [file, check] : kChecks) {
    absl::Status status = check(model);
    if (!status.ok()) return ModelIssue{file, std::move(status)};
  }
  return std::nullopt;
}

// ---------------------------------------------------------------------------------------
// model.json

bool HasIndex(const Model& model) { return !model.vocabulary.empty(); }

int64_t ObservationCount(const Model& model) {
  int64_t count = 0;
  for (const Landmark& landmark : model.landmarks) count += landmark.observations.size();
  return count;
}

int64_t KeypointCount(const Model& model) {
  int64_t count = 0;
  for (const Keyframe& keyframe : model.keyframes) count += keyframe.keypoints.size();
  return count;
}

// The "counts" of model.json, in the order written; ReadModel compares each with what the
// files hold.
std::vector<std::pair<std::string_view, int64_t>> CountsOf(const Model& model) {
  return {{"keyframes", static_cast<int64_t>(model.keyframes.size())},
          {"keypoints", KeypointCount(model)},
          {"landmarks", static_cast<int64_t>(model.landmarks.size())},
          {"observations", ObservationCount(model)},
          {"trajectory_poses", static_cast<int64_t>(model.trajectory.size())},
          {"vocabulary_words", model.vocabulary.num_words()},
          {"database_images", model.database.size()}};
}

// The names in "files" of model.json, in the order written. Without a vocabulary there is
// nothing to index with: vocabulary.bin and database.bin are then not written and "files"
// records null for both.
struct FileEntry {
  std::string_view key;
  std::string_view name;
  bool index;  // null when the model has no vocabulary
};
constexpr FileEntry kFileEntries[] = {
    {"keyframes", kKeyframesName, false},   {"landmarks", kLandmarksName, false},
    {"vocabulary", kVocabularyName, true},  {"database", kDatabaseName, true},
    {"trajectory", kTrajectoryName, false}, {"keyframe_trajectory", kKeyframeTrajectoryName, false},
};

OrderedJson FilesJson(bool has_index) {
  OrderedJson files = OrderedJson::object();
  for (const FileEntry& entry : kFileEntries) {
    files[std::string(entry.key)] =
        entry.index && !has_index ? OrderedJson(nullptr) : OrderedJson(std::string(entry.name));
  }
  return files;
}

// nlohmann throws on dump when a string of the report is not UTF-8.
absl::StatusOr<std::string> FormatModelJson(const Model& model) {
  OrderedJson root;
  root["format"] = std::string(kFormatName);
  root["version"] = kFormatVersion;
  root["camera"] = CameraToJson(model.camera);
  for (const auto& [name, count] : CountsOf(model)) root["counts"][std::string(name)] = count;
  root["files"] = FilesJson(HasIndex(model));
  try {
    root["report"] = OrderedJson(model.report);
    return root.dump(2) + "\n";
  } catch (const Json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat("model report cannot be written: ", e.what()));
  }
}

absl::Status JsonError(std::string_view file, std::string_view key, std::string_view what) {
  return absl::DataLossError(absl::StrCat(ToAbsl(file), ": '", ToAbsl(key), "' ", ToAbsl(what)));
}

absl::Status CheckFormat(const Json& root, std::string_view file) {
  if (!root.is_object()) return absl::DataLossError(absl::StrCat(ToAbsl(file), ": not an object"));
  const auto format = root.find("format");
  if (format == root.end() || !format->is_string() || format->get<std::string>() != kFormatName) {
    return absl::InvalidArgumentError(absl::StrCat(ToAbsl(file), ": 'format' is not \"",
                                                   ToAbsl(kFormatName), "\": not a model file"));
  }
  const auto version = root.find("version");
  if (version == root.end() || !version->is_number_integer() || *version != kFormatVersion) {
    return absl::DataLossError(absl::StrCat(ToAbsl(file), ": unsupported 'version' ",
                                            version == root.end() ? "(missing)" : version->dump(),
                                            " (this build reads version ", kFormatVersion, ")"));
  }
  return absl::OkStatus();
}

// Whether the folder holds vocabulary.bin and database.bin. The other names must be ours,
// so a hand-edited "files" cannot point ReadModel elsewhere.
absl::StatusOr<bool> ParseFiles(const Json& root, std::string_view file) {
  const auto files = root.find("files");
  if (files == root.end() || !files->is_object()) {
    return JsonError(file, "files", "is not an object");
  }
  int null_index_entries = 0;
  for (const FileEntry& entry : kFileEntries) {
    const auto value = files->find(std::string(entry.key));
    const bool is_null = value != files->end() && value->is_null();
    const bool is_name =
        value != files->end() && value->is_string() && value->get<std::string>() == entry.name;
    if (entry.index && is_null) ++null_index_entries;
    if (is_name || (entry.index && is_null)) continue;
    return JsonError(
        file, absl::StrCat("files.", ToAbsl(entry.key)),
        absl::StrCat("must be \"", ToAbsl(entry.name), "\"", entry.index ? " or null" : ""));
  }
  if (null_index_entries == 1) {
    return JsonError(file, "files", "has one of vocabulary and database without the other");
  }
  return null_index_entries == 0;
}

absl::StatusOr<Camera> ParseCamera(const Json& root, std::string_view file) {
  const auto camera = root.find("camera");
  if (camera == root.end()) return JsonError(file, "camera", "is missing");
  absl::StatusOr<ScanCameraConfig> config =
      ParseCameraJson(camera->dump(2), absl::StrCat(ToAbsl(file), " 'camera'"));
  if (!config.ok()) return absl::DataLossError(config.status().message());
  return config->camera;
}

absl::Status CheckCounts(const Json& root, const Model& model, std::string_view file) {
  const auto counts = root.find("counts");
  if (counts == root.end() || !counts->is_object()) {
    return JsonError(file, "counts", "is not an object");
  }
  for (const auto& [name, actual] : CountsOf(model)) {
    const std::string key = absl::StrCat("counts.", ToAbsl(name));
    const auto entry = counts->find(std::string(name));
    if (entry == counts->end() || !entry->is_number_integer()) {
      return JsonError(file, key, "is missing or not an integer");
    }
    if (entry->get<int64_t>() != actual) {
      return JsonError(file, key,
                       absl::StrCat("is ", entry->get<int64_t>(), " but the files hold ", actual));
    }
  }
  return absl::OkStatus();
}

struct ModelHeader {
  Json root;
  bool has_index = false;
};

absl::StatusOr<ModelHeader> ReadModelJson(const fs::path& dir) {
  const std::string file = PathIn(dir, kModelJsonName);
  A3D_ASSIGN_OR_RETURN(const std::string content, ReadFileToString(dir / kModelJsonName));
  ModelHeader header;
  header.root = Json::parse(content, nullptr, /*allow_exceptions=*/false);
  if (header.root.is_discarded()) {
    return absl::DataLossError(absl::StrCat(file, ": not valid JSON"));
  }
  A3D_RETURN_IF_ERROR(CheckFormat(header.root, file));
  A3D_ASSIGN_OR_RETURN(header.has_index, ParseFiles(header.root, file));
  return header;
}

// ---------------------------------------------------------------------------------------
// The folder.

// `dir` must be absent (then created) or an empty directory: WriteModel never mixes its
// files with someone else's, nor overwrites an older model piecemeal.
absl::Status PrepareEmptyFolder(const fs::path& dir) {
  std::error_code error;
  if (!fs::exists(dir, error)) {
    fs::create_directories(dir, error);
    if (error) {
      return absl::PermissionDeniedError(
          absl::StrCat("cannot create model folder '", dir.string(), "': ", error.message()));
    }
    return absl::OkStatus();
  }
  if (!fs::is_directory(dir, error)) {
    return absl::FailedPreconditionError(
        absl::StrCat("model folder '", dir.string(), "' exists and is not a directory"));
  }
  fs::directory_iterator entries(dir, error);
  if (error) {
    return absl::PermissionDeniedError(
        absl::StrCat("cannot list model folder '", dir.string(), "': ", error.message()));
  }
  if (entries != fs::directory_iterator()) {
    return absl::FailedPreconditionError(
        absl::StrCat("model folder '", dir.string(), "' is not empty (it holds '",
                     entries->path().filename().string(),
                     "'); WriteModel writes only into an empty or new folder"));
  }
  return absl::OkStatus();
}

std::vector<TimedPose> KeyframePoses(const Model& model) {
  std::vector<TimedPose> poses;
  poses.reserve(model.keyframes.size());
  for (const Keyframe& keyframe : model.keyframes) {
    poses.push_back({keyframe.timestamp_ns, keyframe.world_from_camera});
  }
  return poses;
}

absl::Status WriteIndex(const Model& model, const fs::path& dir) {
  if (!HasIndex(model)) return absl::OkStatus();
  A3D_RETURN_IF_ERROR(model.vocabulary.Write(dir / kVocabularyName));
  return model.database.Write(dir / kDatabaseName);
}

absl::Status ReadIndex(const fs::path& dir, bool has_index, Model* model) {
  if (!has_index) return absl::OkStatus();
  A3D_ASSIGN_OR_RETURN(model->vocabulary, features::VocabularyTree::Read(dir / kVocabularyName));
  A3D_ASSIGN_OR_RETURN(model->database, features::ImageDatabase::Read(dir / kDatabaseName));
  return absl::OkStatus();
}

absl::Status ReadBinaries(const fs::path& dir, Model* model) {
  A3D_ASSIGN_OR_RETURN(const std::string keyframes, ReadFileToString(dir / kKeyframesName));
  A3D_ASSIGN_OR_RETURN(model->keyframes, DecodeKeyframes(keyframes, PathIn(dir, kKeyframesName)));
  A3D_ASSIGN_OR_RETURN(const std::string landmarks, ReadFileToString(dir / kLandmarksName));
  A3D_ASSIGN_OR_RETURN(model->landmarks, DecodeLandmarks(landmarks, PathIn(dir, kLandmarksName)));
  return absl::OkStatus();
}

absl::Status CheckIsModelFolder(const fs::path& dir) {
  std::error_code error;
  if (!fs::is_directory(dir, error)) {
    return absl::NotFoundError(
        absl::StrCat("model folder '", dir.string(), "' does not exist or is not a directory"));
  }
  if (!fs::exists(dir / kModelJsonName, error)) {
    return absl::NotFoundError(absl::StrCat(
        "'", dir.string(), "' is not a model folder: it has no ", ToAbsl(kModelJsonName),
        " (not a model, or an incomplete one: WriteModel writes model.json last)"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status WriteModel(const Model& model, const fs::path& dir) {
  if (std::optional<ModelIssue> issue = FindModelIssue(model)) {
    return absl::InvalidArgumentError(absl::StrCat("inconsistent model, nothing written to '",
                                                   dir.string(), "': ", issue->status.message()));
  }
  A3D_ASSIGN_OR_RETURN(const std::string model_json, FormatModelJson(model));
  A3D_RETURN_IF_ERROR(PrepareEmptyFolder(dir));
  A3D_RETURN_IF_ERROR(WriteFileAtomically(dir / kKeyframesName, EncodeKeyframes(model.keyframes)));
  A3D_RETURN_IF_ERROR(WriteFileAtomically(dir / kLandmarksName, EncodeLandmarks(model.landmarks)));
  A3D_RETURN_IF_ERROR(WriteIndex(model, dir));
  A3D_RETURN_IF_ERROR(
      WriteFileAtomically(dir / kTrajectoryName, FormatTumTrajectory(model.trajectory)));
  A3D_RETURN_IF_ERROR(WriteFileAtomically(dir / kKeyframeTrajectoryName,
                                          FormatTumTrajectory(KeyframePoses(model))));
  // Last: a folder without model.json is recognisably incomplete.
  return WriteFileAtomically(dir / kModelJsonName, model_json);
}

absl::StatusOr<Model> ReadModel(const fs::path& dir) {
  A3D_RETURN_IF_ERROR(CheckIsModelFolder(dir));
  A3D_ASSIGN_OR_RETURN(const ModelHeader header, ReadModelJson(dir));
  const std::string json_file = PathIn(dir, kModelJsonName);
  Model model;
  A3D_ASSIGN_OR_RETURN(model.camera, ParseCamera(header.root, json_file));
  if (const auto report = header.root.find("report"); report != header.root.end()) {
    model.report = *report;
  }
  A3D_RETURN_IF_ERROR(ReadBinaries(dir, &model));
  A3D_RETURN_IF_ERROR(ReadIndex(dir, header.has_index, &model));
  A3D_ASSIGN_OR_RETURN(model.trajectory, ReadTumTrajectory(dir / kTrajectoryName));
  if (std::optional<ModelIssue> issue = FindModelIssue(model)) {
    return absl::DataLossError(
        absl::StrCat(PathIn(dir, issue->file), ": ", issue->status.message()));
  }
  A3D_RETURN_IF_ERROR(CheckCounts(header.root, model, json_file));
  return model;
}

}  // namespace a3d::slam

#include <cstring>
#include <random>
#include <string>

#include "core/slam/model.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d::slam {
namespace {

namespace fs = std::filesystem;
using ::a3d::testing::ReadTextFile;
using ::a3d::testing::TempDir;
using ::a3d::testing::WriteTextFile;

constexpr int kKeyframes = 3;
constexpr int kKeypointsPerKeyframe = 50;
constexpr int kLandmarks = 60;
constexpr int kTrajectoryPoses = 10;
constexpr int64_t kStartNs = 1'305'031'102'175'304'000;
constexpr int64_t kFrameNs = 33'333'333;

// Bytes of one landmark record in landmarks.bin with `observations` observations: id,
// position, descriptor, count, (keyframe, keypoint) pairs. Tests patch the file with it.
constexpr size_t LandmarkRecordBytes(size_t observations) {
  return 4 + 3 * 8 + 128 + 4 + observations * 8;
}
constexpr size_t kBinaryHeaderBytes = 8 + 4 + 4;
constexpr size_t kKeyframeHeaderBytes = 4 + 4 + 8 + 7 * 8 + 4;
constexpr size_t kKeypointBytes = 8 * 4;

Rigid3d RandomPose(std::mt19937& rng) {
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> uniform(-5.0, 5.0);
  const Eigen::Quaterniond q(normal(rng), normal(rng), normal(rng), normal(rng));
  return Rigid3d(q.normalized(), Eigen::Vector3d(uniform(rng), uniform(rng), uniform(rng)));
}

features::Keypoint RandomKeypoint(std::mt19937& rng) {
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  features::Keypoint keypoint;
  keypoint.pixel = Eigen::Vector2f(639.0f * unit(rng), 479.0f * unit(rng));
  keypoint.size = 2.0f + 30.0f * unit(rng);
  keypoint.angle_deg = 360.0f * unit(rng);
  keypoint.response = 0.1f * unit(rng);
  keypoint.octave = static_cast<int>(rng() % 2000) - 1000;  // OpenCV packs layer bits here
  keypoint.depth_m = 0.3f + 5.0f * unit(rng);
  return keypoint;
}

// Keyframe k's keypoints 0..19 belong to landmarks l with l % 3 == k (keypoint l / 3),
// keypoints 20..39 to landmarks l with (l + 1) % 3 == k (keypoint 20 + l / 3), 40..49 to none.
// So landmark l is observed by keyframe l % 3 at keypoint l / 3, then by keyframe
// (l + 1) % 3 at keypoint 20 + l / 3.
LandmarkObservation Observation(int landmark, int which) {
  if (which == 0) return {landmark % kKeyframes, landmark / kKeyframes};
  return {(landmark + 1) % kKeyframes, 20 + landmark / kKeyframes};
}

Keyframe RandomKeyframe(int id, std::mt19937& rng) {
  Keyframe keyframe;
  keyframe.id = id;
  keyframe.frame_index = 4 * id;
  keyframe.timestamp_ns = kStartNs + keyframe.frame_index * kFrameNs;
  keyframe.world_from_camera = RandomPose(rng);
  keyframe.descriptors.resize(kKeypointsPerKeyframe, 128);
  for (int k = 0; k < kKeypointsPerKeyframe; ++k) {
    keyframe.keypoints.push_back(RandomKeypoint(rng));
    for (int d = 0; d < 128; ++d) keyframe.descriptors(k, d) = static_cast<uint8_t>(rng());
  }
  keyframe.landmark_of_keypoint.assign(kKeypointsPerKeyframe, -1);
  return keyframe;
}

Landmark RandomLandmark(int id, std::mt19937& rng) {
  std::uniform_real_distribution<double> uniform(-10.0, 10.0);
  Landmark landmark;
  landmark.id = id;
  landmark.position_world = Eigen::Vector3d(uniform(rng), uniform(rng), uniform(rng));
  for (uint8_t& value : landmark.descriptor) value = static_cast<uint8_t>(rng());
  landmark.observations = {Observation(id, 0), Observation(id, 1)};
  return landmark;
}

void AddIndex(Model& model) {
  std::vector<const features::Descriptors*> images;
  for (const Keyframe& keyframe : model.keyframes) images.push_back(&keyframe.descriptors);
  features::VocabularyOptions options;
  options.branching = 4;
  options.depth = 2;
  options.kmeans_iterations = 4;
  options.num_threads = 1;
  absl::StatusOr<features::VocabularyTree> vocabulary =
      features::VocabularyTree::Train(images, options);
  ASSERT_TRUE(vocabulary.ok()) << vocabulary.status();
  model.vocabulary = *std::move(vocabulary);
  for (const Keyframe& keyframe : model.keyframes) {
    model.database.Add(keyframe.id, model.vocabulary.Transform(keyframe.descriptors));
  }
}

Model MakeModel(bool with_index = true) {
  std::mt19937 rng(20261212);
  Model model;
  model.camera = Camera::Pinhole(640, 480, 525.123456789012, 524.9, 319.5, 239.25);
  model.camera.model = CameraModelType::kOpenCvRadTan;
  model.camera.distortion = {0.1234567890123, -0.2, 0.001, -0.0005, 0.03};
  for (int i = 0; i < kKeyframes; ++i) model.keyframes.push_back(RandomKeyframe(i, rng));
  for (int l = 0; l < kLandmarks; ++l) {
    model.landmarks.push_back(RandomLandmark(l, rng));
    for (const LandmarkObservation& observation : model.landmarks.back().observations) {
      model.keyframes[observation.keyframe].landmark_of_keypoint[observation.keypoint] = l;
    }
  }
  for (int i = 0; i < kTrajectoryPoses; ++i) {
    model.trajectory.push_back({kStartNs + i * kFrameNs, RandomPose(rng)});
  }
  model.report = {{"keyframes", kKeyframes},
                  {"rmse_px", 0.8125},
                  {"stages", {{"tracking", {{"seconds", 1.5}, {"lost", 0}}}}},
                  {"note", "hand-made"}};
  if (with_index) AddIndex(model);
  return model;
}

void ExpectPoseNear(const Rigid3d& actual, const Rigid3d& expected, const std::string& what) {
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(actual.rotation.coeffs()[i], expected.rotation.coeffs()[i], 1e-12) << what;
  }
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(actual.translation[i], expected.translation[i], 1e-12) << what;
  }
}

void ExpectKeypointEq(const features::Keypoint& a, const features::Keypoint& b,
                      const std::string& what) {
  EXPECT_EQ(a.pixel, b.pixel) << what;
  EXPECT_EQ(a.size, b.size) << what;
  EXPECT_EQ(a.angle_deg, b.angle_deg) << what;
  EXPECT_EQ(a.response, b.response) << what;
  EXPECT_EQ(a.octave, b.octave) << what;
  EXPECT_EQ(a.depth_m, b.depth_m) << what;
}

void ExpectKeyframeEq(const Keyframe& a, const Keyframe& b) {
  const std::string what = "keyframe " + std::to_string(b.id);
  EXPECT_EQ(a.id, b.id) << what;
  EXPECT_EQ(a.frame_index, b.frame_index) << what;
  EXPECT_EQ(a.timestamp_ns, b.timestamp_ns) << what;
  ExpectPoseNear(a.world_from_camera, b.world_from_camera, what);
  ASSERT_EQ(a.keypoints.size(), b.keypoints.size()) << what;
  for (size_t k = 0; k < b.keypoints.size(); ++k) {
    ExpectKeypointEq(a.keypoints[k], b.keypoints[k], what + " keypoint " + std::to_string(k));
  }
  EXPECT_EQ(a.landmark_of_keypoint, b.landmark_of_keypoint) << what;
  ASSERT_EQ(a.descriptors.rows(), b.descriptors.rows()) << what;
  EXPECT_TRUE((a.descriptors.array() == b.descriptors.array()).all()) << what;
}

void ExpectLandmarkEq(const Landmark& a, const Landmark& b) {
  const std::string what = "landmark " + std::to_string(b.id);
  EXPECT_EQ(a.id, b.id) << what;
  EXPECT_NEAR((a.position_world - b.position_world).norm(), 0.0, 1e-12) << what;
  EXPECT_EQ(a.descriptor, b.descriptor) << what;
  ASSERT_EQ(a.observations.size(), b.observations.size()) << what;
  for (size_t k = 0; k < b.observations.size(); ++k) {
    EXPECT_EQ(a.observations[k].keyframe, b.observations[k].keyframe) << what;
    EXPECT_EQ(a.observations[k].keypoint, b.observations[k].keypoint) << what;
  }
}

void ExpectCameraEq(const Camera& a, const Camera& b) {
  EXPECT_EQ(a.model, b.model);
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  EXPECT_EQ(a.fx, b.fx);
  EXPECT_EQ(a.fy, b.fy);
  EXPECT_EQ(a.cx, b.cx);
  EXPECT_EQ(a.cy, b.cy);
  EXPECT_EQ(a.distortion, b.distortion);
}

// The read index answers like the written one: same words for every descriptor, same
// stored vectors.
void ExpectIndexEq(const Model& a, const Model& b) {
  ASSERT_EQ(a.vocabulary.num_words(), b.vocabulary.num_words());
  ASSERT_EQ(a.database.size(), b.database.size());
  for (const Keyframe& keyframe : b.keyframes) {
    EXPECT_EQ(a.vocabulary.Words(keyframe.descriptors), b.vocabulary.Words(keyframe.descriptors));
    const features::BowVector* read = a.database.Get(keyframe.id);
    const features::BowVector* written = b.database.Get(keyframe.id);
    ASSERT_EQ(read == nullptr, written == nullptr) << "keyframe " << keyframe.id;
    if (written != nullptr) {
      EXPECT_EQ(*read, *written) << "keyframe " << keyframe.id;
    }
  }
}

void ExpectModelEq(const Model& a, const Model& b) {
  ExpectCameraEq(a.camera, b.camera);
  ASSERT_EQ(a.keyframes.size(), b.keyframes.size());
  for (size_t i = 0; i < b.keyframes.size(); ++i) ExpectKeyframeEq(a.keyframes[i], b.keyframes[i]);
  ASSERT_EQ(a.landmarks.size(), b.landmarks.size());
  for (size_t i = 0; i < b.landmarks.size(); ++i) ExpectLandmarkEq(a.landmarks[i], b.landmarks[i]);
  ASSERT_EQ(a.trajectory.size(), b.trajectory.size());
  for (size_t i = 0; i < b.trajectory.size(); ++i) {
    EXPECT_EQ(a.trajectory[i].timestamp_ns, b.trajectory[i].timestamp_ns) << "pose " << i;
    ExpectPoseNear(a.trajectory[i].world_from_camera, b.trajectory[i].world_from_camera,
                   "trajectory pose " + std::to_string(i));
  }
  ExpectIndexEq(a, b);
  EXPECT_EQ(a.report, b.report);
}

void ExpectError(const absl::Status& status, absl::StatusCode code, std::string_view text) {
  EXPECT_EQ(status.code(), code) << status;
  EXPECT_NE(std::string(status.message()).find(text), std::string::npos)
      << "expected '" << text << "' in: " << status;
}

// Overwrites 4 bytes of a binary file with a little-endian int32.
void PatchInt32(const fs::path& path, size_t offset, int32_t value) {
  std::string bytes = ReadTextFile(path);
  ASSERT_LE(offset + 4, bytes.size());
  for (int i = 0; i < 4; ++i) bytes[offset + i] = static_cast<char>(value >> (8 * i));
  WriteTextFile(path, bytes);
}

TEST(ModelIoTest, RoundTripKeepsEveryField) {
  const TempDir temp;
  const Model model = MakeModel();
  ASSERT_EQ(model.database.size(), kKeyframes);
  ASSERT_TRUE(WriteModel(model, temp / "model").ok());
  for (const char* name : {"model.json", "keyframes.bin", "landmarks.bin", "vocabulary.bin",
                           "database.bin", "trajectory.txt", "keyframes.txt"}) {
    EXPECT_TRUE(fs::exists(temp / "model" / name)) << name;
  }
  absl::StatusOr<Model> read = ReadModel(temp / "model");
  ASSERT_TRUE(read.ok()) << read.status();
  ExpectModelEq(*read, model);
}

TEST(ModelIoTest, ModelJsonDescribesTheFolder) {
  const TempDir temp;
  ASSERT_TRUE(WriteModel(MakeModel(), temp / "model").ok());
  const nlohmann::json json = nlohmann::json::parse(ReadTextFile(temp / "model" / "model.json"));
  EXPECT_EQ(json["format"], "attention3d-model");
  EXPECT_EQ(json["version"], 1);
  EXPECT_EQ(json["camera"]["model"], "opencv");
  EXPECT_EQ(json["counts"]["keyframes"], kKeyframes);
  EXPECT_EQ(json["counts"]["keypoints"], kKeyframes * kKeypointsPerKeyframe);
  EXPECT_EQ(json["counts"]["landmarks"], kLandmarks);
  EXPECT_EQ(json["counts"]["observations"], 2 * kLandmarks);
  EXPECT_EQ(json["counts"]["trajectory_poses"], kTrajectoryPoses);
  EXPECT_EQ(json["counts"]["vocabulary_words"], 16);  // 4^2
  EXPECT_EQ(json["files"]["database"], "database.bin");
  EXPECT_EQ(json["report"]["stages"]["tracking"]["seconds"], 1.5);
}

TEST(ModelIoTest, WithoutVocabularyTheIndexFilesAreSkipped) {
  const TempDir temp;
  const Model model = MakeModel(/*with_index=*/false);
  ASSERT_TRUE(WriteModel(model, temp / "model").ok());
  EXPECT_FALSE(fs::exists(temp / "model" / "vocabulary.bin"));
  EXPECT_FALSE(fs::exists(temp / "model" / "database.bin"));
  const nlohmann::json json = nlohmann::json::parse(ReadTextFile(temp / "model" / "model.json"));
  EXPECT_TRUE(json["files"]["vocabulary"].is_null());
  absl::StatusOr<Model> read = ReadModel(temp / "model");
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_TRUE(read->vocabulary.empty());
  ExpectModelEq(*read, model);
}

TEST(ModelIoTest, EmptyModelRoundTrips) {
  const TempDir temp;
  Model model;
  model.camera = Camera::Pinhole(320, 240, 300, 300, 159.5, 119.5);
  ASSERT_TRUE(WriteModel(model, temp / "nested" / "model").ok());
  absl::StatusOr<Model> read = ReadModel(temp / "nested" / "model");
  ASSERT_TRUE(read.ok()) << read.status();
  ExpectModelEq(*read, model);
}

TEST(ModelIoTest, EmptyIndexRoundTrips) {
  const TempDir temp;
  Model model = MakeModel();
  model.database = features::ImageDatabase();  // a vocabulary, nothing indexed yet
  ASSERT_TRUE(WriteModel(model, temp / "model").ok());
  absl::StatusOr<Model> read = ReadModel(temp / "model");
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->database.size(), 0);
  ExpectModelEq(*read, model);
}

TEST(ModelIoTest, RefusesANonEmptyFolder) {
  const TempDir temp;
  WriteTextFile(temp / "model" / "notes.txt", "mine");
  const absl::Status status = WriteModel(MakeModel(), temp / "model");
  ExpectError(status, absl::StatusCode::kFailedPrecondition, (temp / "model").string());
  ExpectError(status, absl::StatusCode::kFailedPrecondition, "is not empty (it holds 'notes.txt')");
  EXPECT_FALSE(fs::exists(temp / "model" / "model.json"));
  EXPECT_EQ(ReadTextFile(temp / "model" / "notes.txt"), "mine");
}

TEST(ModelIoTest, TruncatedKeyframesAreDataLossNamingTheRecord) {
  const TempDir temp;
  ASSERT_TRUE(WriteModel(MakeModel(), temp / "model").ok());
  const fs::path path = temp / "model" / "keyframes.bin";
  const std::string bytes = ReadTextFile(path);

  WriteTextFile(path, bytes.substr(0, bytes.size() / 2));  // lands in keyframe 1's descriptors
  ExpectError(ReadModel(temp / "model").status(), absl::StatusCode::kDataLoss,
              "keyframes.bin: truncated in keyframe 1 (descriptors)");

  const size_t keyframe_bytes =
      kKeyframeHeaderBytes + kKeypointsPerKeyframe * (kKeypointBytes + 128);
  const size_t in_keypoint_40 =
      kBinaryHeaderBytes + keyframe_bytes + kKeyframeHeaderBytes + 40 * kKeypointBytes + 5;
  WriteTextFile(path, bytes.substr(0, in_keypoint_40));
  ExpectError(ReadModel(temp / "model").status(), absl::StatusCode::kDataLoss,
              "keyframes.bin: truncated in keyframe 1 (keypoint 40)");

  WriteTextFile(path, bytes + "x");
  ExpectError(ReadModel(temp / "model").status(), absl::StatusCode::kDataLoss,
              "keyframes.bin: 1 unexpected bytes after the last record");
}

TEST(ModelIoTest, BadMagicAndVersionAreDataLossNamingTheFile) {
  const TempDir temp;
  ASSERT_TRUE(WriteModel(MakeModel(), temp / "model").ok());
  const fs::path path = temp / "model" / "landmarks.bin";
  const std::string bytes = ReadTextFile(path);
  WriteTextFile(path, "A3DKFRM1" + bytes.substr(8));
  ExpectError(ReadModel(temp / "model").status(), absl::StatusCode::kDataLoss,
              "landmarks.bin: bad magic (expected 'A3DLMRK1')");
  WriteTextFile(path, bytes);
  PatchInt32(path, 8, 7);
  ExpectError(ReadModel(temp / "model").status(), absl::StatusCode::kDataLoss,
              "landmarks.bin: unsupported version 7");
}

// Landmark 7 is observed first by keyframe 1 at keypoint 2; keypoint 3 of keyframe 1
// belongs to landmark 10.
constexpr int kEditedLandmark = 7;
constexpr int kForeignKeypoint = 3;

TEST(ModelIoTest, InconsistentObservationOnDiskNamesTheLandmark) {
  const TempDir temp;
  const Model model = MakeModel();
  ASSERT_EQ(model.keyframes[1].landmark_of_keypoint[kForeignKeypoint], 10);
  ASSERT_TRUE(WriteModel(model, temp / "model").ok());
  const size_t keypoint_field =
      kBinaryHeaderBytes + kEditedLandmark * LandmarkRecordBytes(2) + LandmarkRecordBytes(0) + 4;
  PatchInt32(temp / "model" / "landmarks.bin", keypoint_field, kForeignKeypoint);
  ExpectError(ReadModel(temp / "model").status(), absl::StatusCode::kDataLoss,
              "landmarks.bin: landmark 7 observation 0: keyframe 1 keypoint 3 has "
              "landmark_of_keypoint 10, not 7");
}

TEST(ModelIoTest, WriteRejectsAnInconsistentModelBeforeWritingAnything) {
  const TempDir temp;
  Model model = MakeModel();
  model.landmarks[kEditedLandmark].observations[0].keypoint = kForeignKeypoint;
  ExpectError(WriteModel(model, temp / "model"), absl::StatusCode::kInvalidArgument,
              "landmark 7 observation 0: keyframe 1 keypoint 3 has landmark_of_keypoint 10");
  EXPECT_FALSE(fs::exists(temp / "model"));
}

TEST(ModelIoTest, WriteRejectsBrokenIdsAndAssignments) {
  const TempDir temp;
  Model out_of_range = MakeModel(false);
  out_of_range.keyframes[2].landmark_of_keypoint[45] = kLandmarks;
  ExpectError(WriteModel(out_of_range, temp / "a"), absl::StatusCode::kInvalidArgument,
              "keyframe 2 keypoint 45: landmark_of_keypoint 60 is outside [-1, 60)");

  Model unlisted = MakeModel(false);
  unlisted.keyframes[0].landmark_of_keypoint[45] = 5;  // landmark 5 does not observe it
  ExpectError(WriteModel(unlisted, temp / "b"), absl::StatusCode::kInvalidArgument,
              "keyframe 0 keypoint 45: landmark_of_keypoint is 5 but landmark 5 does not list");

  Model wrong_id = MakeModel(false);
  wrong_id.landmarks[4].id = 40;
  ExpectError(WriteModel(wrong_id, temp / "c"), absl::StatusCode::kInvalidArgument,
              "landmark 4: id is 40");

  Model short_descriptors = MakeModel(false);
  short_descriptors.keyframes[1].descriptors.conservativeResize(49, 128);
  ExpectError(WriteModel(short_descriptors, temp / "d"), absl::StatusCode::kInvalidArgument,
              "keyframe 1: 50 keypoints but 49 descriptor rows");
  EXPECT_TRUE(fs::is_empty(temp.path()));
}

TEST(ModelIoTest, CountsInModelJsonMustMatchTheFiles) {
  const TempDir temp;
  ASSERT_TRUE(WriteModel(MakeModel(), temp / "model").ok());
  const fs::path path = temp / "model" / "model.json";
  nlohmann::json json = nlohmann::json::parse(ReadTextFile(path));
  json["counts"]["observations"] = 119;
  WriteTextFile(path, json.dump(2));
  ExpectError(ReadModel(temp / "model").status(), absl::StatusCode::kDataLoss,
              "'counts.observations' is 119 but the files hold 120");
}

TEST(ModelIoTest, MissingModelJsonIsNotFound) {
  const TempDir temp;
  ASSERT_TRUE(WriteModel(MakeModel(), temp / "model").ok());
  fs::remove(temp / "model" / "model.json");
  ExpectError(ReadModel(temp / "model").status(), absl::StatusCode::kNotFound,
              "is not a model folder: it has no model.json");
  ExpectError(ReadModel(temp / "absent").status(), absl::StatusCode::kNotFound, "does not exist");
}

}  // namespace
}  // namespace a3d::slam

#pragma once
// The visual model of a place, as the model builder (model_builder.h) makes it and
// localization reads it: keyframes with their SIFT keypoints and descriptors, landmarks in
// world coordinates with descriptors and observations, the retrieval index over the
// keyframes, the trajectory of every tracked scan frame, and the build report.
//
// On disk (WriteModel / ReadModel), one folder:
//   model.json       format version, camera, counts, the build report
//   keyframes.bin    poses, keypoints (pixel, size, angle, depth), descriptors, landmark ids
//   landmarks.bin    positions, descriptors, observations
//   vocabulary.bin   the vocabulary tree (core/features/vocabulary_tree.h)
//   database.bin     the keyframes' bag-of-words vectors (ImageDatabase, image id = keyframe id)
//   trajectory.txt   TUM, world_from_camera of every tracked frame
//   keyframes.txt    TUM, world_from_camera of every keyframe
// Binary files are little-endian with a magic, a version and counts that ReadModel checks.

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "core/camera/camera.h"
#include "core/features/features.h"
#include "core/features/vocabulary_tree.h"
#include "core/geometry/rigid3.h"
#include "core/scan/scan.h"

namespace a3d::slam {

struct Keyframe {
  int id = 0;               // index into Model::keyframes
  int frame_index = 0;      // index into the scan's frames
  int64_t timestamp_ns = 0;
  Rigid3d world_from_camera;
  std::vector<features::Keypoint> keypoints;
  features::Descriptors descriptors;          // one row per keypoint
  std::vector<int> landmark_of_keypoint;      // landmark id or -1, per keypoint
};

struct LandmarkObservation {
  int keyframe = 0;
  int keypoint = 0;
};

struct Landmark {
  int id = 0;  // index into Model::landmarks
  Eigen::Vector3d position_world = Eigen::Vector3d::Zero();
  std::array<uint8_t, 128> descriptor{};  // of the observation that created it
  std::vector<LandmarkObservation> observations;
};

struct Model {
  Camera camera;
  std::vector<Keyframe> keyframes;
  std::vector<Landmark> landmarks;
  features::VocabularyTree vocabulary;
  features::ImageDatabase database;
  std::vector<TimedPose> trajectory;  // every tracked frame, in time order
  nlohmann::json report = nlohmann::json::object();
};

// Writes into `dir` (created; must be empty or absent). Files are written atomically.
absl::Status WriteModel(const Model& model, const std::filesystem::path& dir);
// Reads a folder written by WriteModel; DataLoss / InvalidArgument naming the file and the
// record that is inconsistent (landmark ids out of range, truncated arrays, ...).
absl::StatusOr<Model> ReadModel(const std::filesystem::path& dir);

}  // namespace a3d::slam

#pragma once
// Where the synthetic data set's ground truth (D/groundtruth/) and a pipeline's results
// (OUT/) live; docs/evaluation.md lists the files.

#include <filesystem>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace a3d {

struct GroundTruthPaths {
  explicit GroundTruthPaths(const std::filesystem::path& data_dir);

  std::filesystem::path dir;  // D/groundtruth
  std::filesystem::path sim_config_json;   // D/config.json (a3d-sim's options)
  std::filesystem::path scan_camera_json;  // D/scan/camera.json
  std::filesystem::path scene_ply;
  std::filesystem::path rois_json;
  std::filesystem::path scan_trajectory;
  std::filesystem::path roi2d_csv;
  std::filesystem::path aoi_stats_json;
  std::filesystem::path recordings_dir;
  std::filesystem::path CameraTrajectory(const std::string& participant) const;
  std::filesystem::path GazeTruth(const std::string& participant) const;
  // The sub-folders of groundtruth/recordings, sorted; NotFound when the folder is missing.
  absl::StatusOr<std::vector<std::string>> Participants() const;
};

struct ResultPaths {
  explicit ResultPaths(const std::filesystem::path& results_dir);

  std::filesystem::path dir;
  std::filesystem::path slam_trajectory;    // slam/trajectory.txt
  std::filesystem::path mesh_ply;           // mesh/mesh.ply
  std::filesystem::path localization_dir;   // localization/
  std::filesystem::path gaze_dir;           // gaze/
  std::filesystem::path roi2d_detections;   // roi2d/detections.csv
  std::filesystem::path roi3d_auto;         // roi3d/auto/roi_faces.csv (project-rois' folder), else roi3d/auto.csv
  std::filesystem::path roi3d_manual;       // roi3d/manual/roi_faces.csv, else roi3d/manual.csv
  std::filesystem::path aoi_stats_json;     // aoi/aoi_stats.json
  std::filesystem::path CameraTrajectory(const std::string& participant) const;
  std::filesystem::path GazeHits(const std::string& participant) const;
  std::filesystem::path Fixations(const std::string& participant) const;  // gaze/<P>/fixations.csv
};

}  // namespace a3d

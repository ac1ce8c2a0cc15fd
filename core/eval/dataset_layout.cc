#include "core/eval/dataset_layout.h"

#include <algorithm>
#include <system_error>

#include "absl/strings/str_cat.h"

namespace a3d {
namespace fs = std::filesystem;

GroundTruthPaths::GroundTruthPaths(const fs::path& data_dir)
    : dir(data_dir / "groundtruth"),
      sim_config_json(data_dir / "config.json"),
      scan_camera_json(data_dir / "scan" / "camera.json"),
      scene_ply(dir / "scene.ply"),
      rois_json(dir / "rois.json"),
      scan_trajectory(dir / "scan_trajectory.txt"),
      roi2d_csv(dir / "roi2d.csv"),
      aoi_stats_json(dir / "aoi_stats.json"),
      recordings_dir(dir / "recordings") {}

fs::path GroundTruthPaths::CameraTrajectory(const std::string& participant) const {
  return recordings_dir / participant / "camera_trajectory.txt";
}

fs::path GroundTruthPaths::GazeTruth(const std::string& participant) const {
  return recordings_dir / participant / "gaze_truth.csv";
}

absl::StatusOr<std::vector<std::string>> GroundTruthPaths::Participants() const {
  std::error_code error;
  if (!fs::is_directory(recordings_dir, error)) {
    return absl::NotFoundError(absl::StrCat(recordings_dir.string(), ": no such folder"));
  }
  std::vector<std::string> participants;
  fs::directory_iterator it(recordings_dir, error);
  for (; !error && it != fs::directory_iterator(); it.increment(error)) {
    std::error_code type_error;
    if (it->is_directory(type_error)) participants.push_back(it->path().filename().string());
  }
  if (error) {
    return absl::UnavailableError(
        absl::StrCat(recordings_dir.string(), ": cannot list: ", error.message()));
  }
  std::sort(participants.begin(), participants.end());
  return participants;
}

namespace {

// project-rois' output folder (OUT/roi3d/auto/roi_faces.csv) when it is there, else the file.
fs::path FirstExisting(const fs::path& preferred, const fs::path& otherwise) {
  std::error_code error;
  return fs::exists(preferred, error) ? preferred : otherwise;
}

}  // namespace

ResultPaths::ResultPaths(const fs::path& results_dir)
    : dir(results_dir),
      slam_trajectory(dir / "slam" / "trajectory.txt"),
      mesh_ply(dir / "mesh" / "mesh.ply"),
      localization_dir(dir / "localization"),
      gaze_dir(dir / "gaze"),
      roi2d_detections(dir / "roi2d" / "detections.csv"),
      roi3d_auto(FirstExisting(dir / "roi3d" / "auto" / "roi_faces.csv", dir / "roi3d" / "auto.csv")),
      roi3d_manual(FirstExisting(dir / "roi3d" / "manual" / "roi_faces.csv", dir / "roi3d" / "manual.csv")),
      aoi_stats_json(dir / "aoi" / "aoi_stats.json") {}

fs::path ResultPaths::CameraTrajectory(const std::string& participant) const {
  return localization_dir / participant / "camera_trajectory.txt";
}

fs::path ResultPaths::GazeHits(const std::string& participant) const {
  return gaze_dir / participant / "gaze_hits.csv";
}

fs::path ResultPaths::Fixations(const std::string& participant) const {
  return gaze_dir / participant / "fixations.csv";
}

}  // namespace a3d

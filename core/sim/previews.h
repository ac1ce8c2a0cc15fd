#pragma once
// Pictures of a synthetic capture for a person to look at: the floor plan with the paths,
// one scan frame (colour and depth), one ETG frame with its gaze point.

#include <filesystem>
#include <vector>

#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "core/scan/scan.h"
#include "core/sim/scene.h"

namespace a3d::sim {

// Top view: walls, shelf fronts coloured by their product, scanner path (blue) and
// participant paths (one colour each), 100 px per metre.
cv::Mat DrawFloorPlan(const SimScene& scene, const std::vector<TimedPose>& scan_path,
                      const std::vector<std::vector<TimedPose>>& participant_paths);

// Writes floorplan.png, scan_frame.png (colour | false-colour depth) and etg_frame.png
// (skipped when its image is empty) into `dir`.
absl::Status WritePreviews(const SimScene& scene, const std::vector<TimedPose>& scan_path,
                           const std::vector<std::vector<TimedPose>>& participant_paths, const cv::Mat& scan_colour,
                           const cv::Mat& scan_depth, const cv::Mat& etg_frame, const std::filesystem::path& dir);

}  // namespace a3d::sim

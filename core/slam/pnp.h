#pragma once
// Camera pose from 2D-3D matches by PnP RANSAC. It works on normalized image coordinates
// (undistorted x/z, y/z), so every camera model serves once its pixels are turned into rays
// with Camera::PixelToRay: the Kinect's pinhole and the wide-angle fisheye of eye-tracking
// glasses alike. Refine the result with RefinePose (optimization.h), starting from `inlier`.

#include <optional>
#include <vector>

#include <Eigen/Core>

#include "core/geometry/rigid3.h"
#include "core/slam/optimization.h"

namespace a3d::slam {

struct PnpEstimate {
  Rigid3d world_from_camera;
  std::vector<bool> inlier;  // per 2D-3D match; what RefinePose starts from
};

// OpenCV's solvePnPRansac with the AP3P minimal solver. `threshold_px` is the inlier
// reprojection error in pixels of a camera with focal length `focal_px` (the normalized
// threshold is their ratio). nullopt when fewer than `min_inliers` (and 4) matches agree,
// the two vectors differ in size, or the solver fails.
std::optional<PnpEstimate> PnpRansac(const std::vector<Eigen::Vector3d>& points_world,
                                     const std::vector<PointObservation>& observations, double focal_px,
                                     double threshold_px, int min_inliers, int iterations);

}  // namespace a3d::slam

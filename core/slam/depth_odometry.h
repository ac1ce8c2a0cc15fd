#pragma once
// Frame-to-frame depth odometry: point-to-plane ICP with projective data association
// (Newcombe et al. 2011, KinectFusion; Low 2004 for the linearization), the model builder's
// fallback where the image has too little texture to track (a corner, a shelf end at the
// turn of an aisle) but the depth still has shape. A weak prior toward the prediction keeps
// the solve stable; a view whose surfaces face fewer than three directions (a bare wall)
// fails instead, because there the result would be the prediction, not a measurement.

#include <Eigen/Core>

#include "core/camera/camera.h"
#include "core/features/features.h"
#include "core/geometry/rigid3.h"

namespace a3d::slam {

struct DepthOdometryOptions {
  int point_step_px = 6;          // current-frame points sampled on this grid
  int normal_step_px = 3;         // neighbour distance for normals in the previous frame
  int max_iterations = 15;
  double max_distance_m = 0.08;   // correspondences further apart are dropped
  double min_normal_cos = 0.8;    // normals of corresponding points must agree this well
  double prior_weight = 1e-2;     // pull toward the prediction, relative to the data's scale
  double min_inlier_fraction = 0.4;
  int min_inliers = 500;
  // Smallest eigenvalue of the mean n n^T over the correspondences: 0 for one plane, 0 for
  // two, up to 1/3 for normals spread evenly over three axes.
  double min_normal_spread = 0.03;
};

struct DepthOdometryResult {
  bool ok = false;
  Rigid3d previous_from_current;
  int points = 0;
  int inliers = 0;
  double rms_m = 0;
  double normal_spread = 0;
};

// Aligns `current` to `previous` (same size, registered to `camera`, a pinhole or any model
// whose Project/Unproject apply) starting from `predicted_previous_from_current`.
DepthOdometryResult AlignDepth(const features::DepthImage& previous, const features::DepthImage& current,
                               const Camera& camera, const Rigid3d& predicted_previous_from_current,
                               const DepthOdometryOptions& options = {});

}  // namespace a3d::slam

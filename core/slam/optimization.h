#pragma once
// The three least-squares problems of the model builder, solved with Ceres:
//  - RefinePose: one camera pose from 2D-3D matches (tracking, relocalization),
//  - BundleAdjust: keyframe poses and landmark positions together (local and global BA),
//  - OptimizePoseGraph: keyframe poses from relative-pose constraints (loop closure).
//
// Observations are undistorted normalized image coordinates (x/z, y/z) so any camera model
// works; residuals are scaled by `focal_px` so thresholds and robust losses are in pixels.
// An observation with a measured depth (> 0) adds a depth residual (predicted z - measured
// z) / sigma(z), sigma(z) = depth_sigma_at_1m_m * z^2 (structured-light depth noise grows
// with the square of the distance; Khoshelham & Elberink 2012).

#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/geometry/rigid3.h"

namespace a3d::slam {

struct PointObservation {
  Eigen::Vector2d normalized = Eigen::Vector2d::Zero();  // undistorted x/z, y/z
  double depth_m = 0;  // measured depth along the optical axis; <= 0: none
};

struct ResidualOptions {
  double focal_px = 525;          // scales normalized residuals to pixels
  double huber_px = 2.0;          // robust loss on the reprojection residual (Huber)
  bool use_depth = true;
  double depth_sigma_at_1m_m = 0.004;
  double depth_huber = 2.0;       // robust loss on the (whitened) depth residual
};

struct PoseRefinementOptions {
  ResidualOptions residuals;
  int max_iterations = 10;
  // After solving, observations with reprojection error above `outlier_px` (or a whitened
  // depth error above `outlier_depth_sigmas`) are marked outliers and the pose is solved
  // again without them, `rounds` times in all.
  double outlier_px = 4.0;
  double outlier_depth_sigmas = 4.0;
  int rounds = 2;
};

struct PoseRefinementResult {
  Rigid3d world_from_camera;
  std::vector<bool> inlier;  // per observation
  int num_inliers = 0;
  double rms_reprojection_px = 0;  // over inliers
};

// InvalidArgument when sizes differ or there are fewer than 3 observations; the result may
// have few inliers (the caller decides whether tracking succeeded).
//
// `initial_inlier` (empty, or one flag per observation) says which observations the first
// round uses; the outlier rounds then classify all of them again. Pass the inliers of a PnP
// RANSAC: with many outliers in the first round Huber (which caps but does not cancel their
// pull) drags the pose off, and the rounds then keep the points that fit the wrong pose. On
// a relocalization with half the matches wrong that turned a 0.13 degree RANSAC pose into a
// 3.4 degree one.
absl::StatusOr<PoseRefinementResult> RefinePose(const std::vector<Eigen::Vector3d>& points_world,
                                                const std::vector<PointObservation>& observations,
                                                const Rigid3d& initial_world_from_camera,
                                                const PoseRefinementOptions& options,
                                                const std::vector<bool>& initial_inlier = {});

struct BundleAdjustmentProblem {
  std::vector<Rigid3d> world_from_camera;
  std::vector<bool> pose_fixed;            // same size as world_from_camera
  std::vector<Eigen::Vector3d> points_world;
  struct Observation {
    int pose = 0;
    int point = 0;
    PointObservation observation;
  };
  std::vector<Observation> observations;
};

struct BundleAdjustmentOptions {
  ResidualOptions residuals;
  int max_iterations = 15;
  int num_threads = 2;
  double max_solver_time_s = 1e9;
};

struct BundleAdjustmentReport {
  double initial_cost = 0;
  double final_cost = 0;
  int iterations = 0;
  // After the solve, per observation: reprojection error in pixels and whitened depth error
  // (0 without depth), for outlier culling by the caller.
  std::vector<double> reprojection_error_px;
  std::vector<double> depth_error_sigmas;
};

// Variable poses that share no point, directly or through each other, with a fixed pose can
// move as a group without changing a residual (a keyframe made where nothing of the map was
// in view, and the ones after it); a solver then drifts them off. The pose of each such group
// with the smallest `order` (one value per pose: the keyframe id, say) is made fixed.
void HoldUnanchoredGroups(const std::vector<int>& order, BundleAdjustmentProblem* problem);

// Optimizes the non-fixed poses and every point in place. InvalidArgument for indices out of
// range or mismatched sizes. Points seen by no observation are left unchanged.
absl::StatusOr<BundleAdjustmentReport> BundleAdjust(BundleAdjustmentProblem* problem,
                                                    const BundleAdjustmentOptions& options);

struct PoseGraphEdge {
  int i = 0;
  int j = 0;
  Rigid3d i_from_j;  // measured: world_from_i^-1 * world_from_j
  double translation_weight = 1.0;  // 1 / standard deviation, per metre
  double rotation_weight = 1.0;     // 1 / standard deviation, per radian
};

struct PoseGraphOptions {
  int max_iterations = 50;
  int num_threads = 2;
  double huber = 0;  // 0: plain least squares; > 0: Huber on the whitened residual
};

struct PoseGraphReport {
  double initial_cost = 0;
  double final_cost = 0;
  int iterations = 0;
};

// Optimizes every node not in `fixed_nodes` in place (at least one node must be fixed, or
// node 0 is). InvalidArgument for node indices out of range.
absl::StatusOr<PoseGraphReport> OptimizePoseGraph(std::vector<Rigid3d>* world_from_node,
                                                  const std::vector<PoseGraphEdge>& edges,
                                                  const std::vector<int>& fixed_nodes,
                                                  const PoseGraphOptions& options);

}  // namespace a3d::slam

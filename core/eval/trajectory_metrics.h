#pragma once
// Trajectory errors against ground truth, as in the TUM RGB-D benchmark tools
// (docs/evaluation.md, "SLAM trajectory"):
//  - ATE: RMSE of camera positions after a least-squares alignment of the estimated to the
//    true positions (rigid; similarity with `estimate_scale`), poses associated by
//    timestamp;
//  - RPE per metre: for every associated pose i, the first later pose j with at least
//    `rpe_distance_m` of true path between them; the error of the relative motion
//    (true_i^-1 true_j)^-1 (est_i^-1 est_j), its translation (m) and rotation angle (deg)
//    divided by the true path length between i and j, averaged over all pairs.

#include <cstdint>
#include <optional>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/eval/alignment.h"
#include "core/scan/scan.h"

namespace a3d {

struct PoseAssociationOptions {
  // An estimated pose takes the true pose nearest in time when within this (TUM: 10 ms).
  int64_t max_time_difference_ns = 10'000'000;
};

// An estimated pose and the true pose associated with it.
struct AssociatedPose {
  int64_t timestamp_ns = 0;  // of the estimated pose
  int true_index = 0;        // into the true trajectory
  Rigid3d world_from_camera_true;
  Rigid3d world_from_camera_estimated;
};

// One-to-one in time order: each estimated pose takes the nearest unused true pose within
// the limit. Both inputs must be in time order.
std::vector<AssociatedPose> AssociatePoses(const std::vector<TimedPose>& estimated,
                                           const std::vector<TimedPose>& truth,
                                           const PoseAssociationOptions& options = {});

struct TrajectoryErrorOptions {
  PoseAssociationOptions association;
  bool estimate_scale = false;  // similarity alignment (monocular); RGB-D is metric
  double rpe_distance_m = 1.0;  // true path length between the poses of an RPE pair
  absl::Status Validate() const;
};

struct TrajectoryErrors {
  int64_t estimated_poses = 0;
  int64_t true_poses = 0;
  int64_t associated_poses = 0;
  SimilarityTransform truth_from_estimate;  // the alignment used for the ATE
  double ate_rmse_m = 0.0;
  double ate_mean_m = 0.0;
  double ate_median_m = 0.0;
  double ate_max_m = 0.0;
  int64_t rpe_pairs = 0;
  // nullopt when no pair is `rpe_distance_m` apart (a true path shorter than that).
  std::optional<double> rpe_trans_m_per_m;
  std::optional<double> rpe_rot_deg_per_m;
};

// FailedPrecondition when fewer than 3 poses associate (nothing to align).
absl::StatusOr<TrajectoryErrors> ComputeTrajectoryErrors(const std::vector<TimedPose>& estimated,
                                                         const std::vector<TimedPose>& truth,
                                                         const TrajectoryErrorOptions& options = {});

}  // namespace a3d

#include "core/eval/trajectory_metrics.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "core/eval/statistics.h"
#include "core/util/status.h"

namespace a3d {
namespace {

// Index of the true pose nearest in time to `timestamp_ns`, or -1 when none is within the limit.
int NearestTruePose(const std::vector<TimedPose>& truth, int64_t timestamp_ns,
                    int64_t max_difference_ns) {
  const auto after = std::lower_bound(
      truth.begin(), truth.end(), timestamp_ns,
      [](const TimedPose& pose, int64_t t) { return pose.timestamp_ns < t; });
  int best = -1;
  int64_t best_difference = 0;
  for (auto it : {after == truth.begin() ? after : after - 1, after}) {
    if (it == truth.end()) continue;
    const int64_t difference = std::llabs(it->timestamp_ns - timestamp_ns);
    if (difference > max_difference_ns) continue;
    if (best < 0 || difference < best_difference) {  // ties: the earlier pose
      best = static_cast<int>(it - truth.begin());
      best_difference = difference;
    }
  }
  return best;
}

// Cumulative length of the true path up to each true pose.
std::vector<double> CumulativePathLength(const std::vector<TimedPose>& truth) {
  std::vector<double> length(truth.size(), 0.0);
  for (size_t i = 1; i < truth.size(); ++i) {
    length[i] = length[i - 1] + TranslationDistance(truth[i].world_from_camera,
                                                    truth[i - 1].world_from_camera);
  }
  return length;
}

// Applies the scale of the alignment to the estimated camera centre.
Rigid3d Scaled(const Rigid3d& world_from_camera, double scale) {
  return Rigid3d(world_from_camera.rotation, scale * world_from_camera.translation);
}

void ComputeAte(const std::vector<AssociatedPose>& pairs, TrajectoryErrors* errors) {
  std::vector<double> distances;
  distances.reserve(pairs.size());
  for (const AssociatedPose& pair : pairs) {
    const Eigen::Vector3d p_aligned =
        errors->truth_from_estimate * pair.world_from_camera_estimated.translation;
    distances.push_back((p_aligned - pair.world_from_camera_true.translation).norm());
  }
  const SampleSummary summary = Summarize(distances);
  errors->ate_rmse_m = summary.rms;
  errors->ate_mean_m = summary.mean;
  errors->ate_median_m = summary.median;
  errors->ate_max_m = summary.max;
}

void ComputeRpe(const std::vector<AssociatedPose>& pairs, const std::vector<double>& path_length,
                double scale, double distance_m, TrajectoryErrors* errors) {
  std::vector<double> along(pairs.size());
  for (size_t k = 0; k < pairs.size(); ++k) along[k] = path_length[pairs[k].true_index];
  double trans_sum = 0.0;
  double rot_sum = 0.0;
  for (size_t i = 0; i < pairs.size(); ++i) {
    const auto j_it = std::lower_bound(along.begin() + i, along.end(), along[i] + distance_m);
    if (j_it == along.end()) break;  // `along` is non-decreasing: no later i has a partner
    const size_t j = j_it - along.begin();
    const double separation_m = along[j] - along[i];
    const Rigid3d true_motion = pairs[i].world_from_camera_true.Inverse() *
                                pairs[j].world_from_camera_true;
    const Rigid3d estimated_motion =
        Scaled(pairs[i].world_from_camera_estimated, scale).Inverse() *
        Scaled(pairs[j].world_from_camera_estimated, scale);
    const Rigid3d error = true_motion.Inverse() * estimated_motion;
    trans_sum += error.translation.norm() / separation_m;
    rot_sum += RotationDistanceDeg(Rigid3d(), error) / separation_m;
    ++errors->rpe_pairs;
  }
  if (errors->rpe_pairs == 0) return;
  errors->rpe_trans_m_per_m = trans_sum / errors->rpe_pairs;
  errors->rpe_rot_deg_per_m = rot_sum / errors->rpe_pairs;
}

}  // namespace

std::vector<AssociatedPose> AssociatePoses(const std::vector<TimedPose>& estimated,
                                           const std::vector<TimedPose>& truth,
                                           const PoseAssociationOptions& options) {
  std::vector<AssociatedPose> pairs;
  std::vector<bool> used(truth.size(), false);
  for (const TimedPose& pose : estimated) {
    const int index = NearestTruePose(truth, pose.timestamp_ns, options.max_time_difference_ns);
    if (index < 0 || used[index]) continue;
    used[index] = true;
    pairs.push_back(AssociatedPose{pose.timestamp_ns, index, truth[index].world_from_camera,
                                   pose.world_from_camera});
  }
  return pairs;
}

absl::Status TrajectoryErrorOptions::Validate() const {
  if (association.max_time_difference_ns < 0) {
    return absl::InvalidArgumentError("max_time_difference_ns must be >= 0");
  }
  if (!(rpe_distance_m > 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("rpe_distance_m must be > 0, got ", rpe_distance_m));
  }
  return absl::OkStatus();
}

absl::StatusOr<TrajectoryErrors> ComputeTrajectoryErrors(const std::vector<TimedPose>& estimated,
                                                         const std::vector<TimedPose>& truth,
                                                         const TrajectoryErrorOptions& options) {
  A3D_RETURN_IF_ERROR(options.Validate());
  TrajectoryErrors errors;
  errors.estimated_poses = static_cast<int64_t>(estimated.size());
  errors.true_poses = static_cast<int64_t>(truth.size());
  const std::vector<AssociatedPose> pairs = AssociatePoses(estimated, truth, options.association);
  errors.associated_poses = static_cast<int64_t>(pairs.size());
  if (pairs.size() < 3) {
    return absl::FailedPreconditionError(absl::StrCat(
        "only ", pairs.size(), " of ", estimated.size(), " estimated poses are within ",
        options.association.max_time_difference_ns / 1e6,
        " ms of a true pose; at least 3 are needed to align the trajectories"));
  }
  std::vector<Eigen::Vector3d> p_estimated;
  std::vector<Eigen::Vector3d> p_true;
  for (const AssociatedPose& pair : pairs) {
    p_estimated.push_back(pair.world_from_camera_estimated.translation);
    p_true.push_back(pair.world_from_camera_true.translation);
  }
  A3D_ASSIGN_OR_RETURN(errors.truth_from_estimate,
                       AlignPointSets(p_estimated, p_true, options.estimate_scale));
  ComputeAte(pairs, &errors);
  ComputeRpe(pairs, CumulativePathLength(truth), errors.truth_from_estimate.scale,
             options.rpe_distance_m, &errors);
  return errors;
}

}  // namespace a3d

#include "core/eval/localization_metrics.h"

#include "core/eval/statistics.h"

namespace a3d {

LocalizationMetrics ComputeLocalizationMetrics(const std::vector<TimedPose>& estimated,
                                               const std::vector<TimedPose>& truth,
                                               const SimilarityTransform& truth_from_results,
                                               const PoseAssociationOptions& association) {
  LocalizationMetrics metrics;
  metrics.true_frames = static_cast<int64_t>(truth.size());
  metrics.result_poses = static_cast<int64_t>(estimated.size());
  const std::vector<AssociatedPose> pairs = AssociatePoses(estimated, truth, association);
  metrics.localized_frames = static_cast<int64_t>(pairs.size());
  for (const AssociatedPose& pair : pairs) {
    const Rigid3d world_from_camera = truth_from_results.TransformPose(pair.world_from_camera_estimated);
    metrics.position_error_m.push_back(
        TranslationDistance(world_from_camera, pair.world_from_camera_true));
    metrics.rotation_error_deg.push_back(
        RotationDistanceDeg(world_from_camera, pair.world_from_camera_true));
  }
  return metrics;
}

double LocalizationMetrics::Rate() const {
  return true_frames > 0 ? static_cast<double>(localized_frames) / true_frames : 0.0;
}

void LocalizationMetrics::Add(const LocalizationMetrics& other) {
  true_frames += other.true_frames;
  result_poses += other.result_poses;
  localized_frames += other.localized_frames;
  AppendValues(other.position_error_m, &position_error_m);
  AppendValues(other.rotation_error_deg, &rotation_error_deg);
}

}  // namespace a3d

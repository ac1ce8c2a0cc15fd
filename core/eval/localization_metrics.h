#pragma once
// ETG scene-camera localization against the true camera trajectory (docs/evaluation.md,
// "Localization"): rate = localized frames / true frames, and the pose errors of the
// localized frames after mapping them into the true world frame.

#include <cstdint>
#include <vector>

#include "core/eval/alignment.h"
#include "core/eval/trajectory_metrics.h"

namespace a3d {

struct LocalizationMetrics {
  int64_t true_frames = 0;
  int64_t result_poses = 0;
  int64_t localized_frames = 0;  // result poses associated with a true frame
  // Per localized frame, in the true world frame.
  std::vector<double> position_error_m;
  std::vector<double> rotation_error_deg;

  double Rate() const;  // localized_frames / true_frames (0 without true frames)
  // Pools another participant's frames into these.
  void Add(const LocalizationMetrics& other);
};

LocalizationMetrics ComputeLocalizationMetrics(const std::vector<TimedPose>& estimated,
                                               const std::vector<TimedPose>& truth,
                                               const SimilarityTransform& truth_from_results = {},
                                               const PoseAssociationOptions& association = {});

}  // namespace a3d

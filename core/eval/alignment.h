#pragma once
// Least-squares alignment of corresponding point sets (Umeyama 1991; Horn's closed form
// without scale), as the TUM RGB-D benchmark tools align an estimated trajectory to the
// ground truth before computing the absolute trajectory error.

#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/geometry/rigid3.h"

namespace a3d {

// p_target = scale * (target_from_source.rotation * p_source) + target_from_source.translation
struct SimilarityTransform {
  double scale = 1.0;
  Rigid3d target_from_source;

  Eigen::Vector3d operator*(const Eigen::Vector3d& p_source) const {
    return scale * (target_from_source.rotation * p_source) + target_from_source.translation;
  }
  // A camera pose source_from_camera as target_from_camera: rotated, its centre mapped.
  Rigid3d TransformPose(const Rigid3d& source_from_camera) const {
    return Rigid3d(target_from_source.rotation * source_from_camera.rotation,
                   *this * source_from_camera.translation);
  }
};

// Minimises sum |p_target - T * p_source|^2 over rotations and translations (and the
// scale when `estimate_scale`). Needs at least 3 pairs of the same count, else
// InvalidArgument; with `estimate_scale`, source points must not all coincide.
absl::StatusOr<SimilarityTransform> AlignPointSets(const std::vector<Eigen::Vector3d>& p_source,
                                                   const std::vector<Eigen::Vector3d>& p_target,
                                                   bool estimate_scale);

}  // namespace a3d

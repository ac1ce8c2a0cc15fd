#include "core/eval/alignment.h"

#include <Eigen/Geometry>

#include "absl/strings/str_cat.h"

namespace a3d {

absl::StatusOr<SimilarityTransform> AlignPointSets(const std::vector<Eigen::Vector3d>& p_source,
                                                   const std::vector<Eigen::Vector3d>& p_target,
                                                   bool estimate_scale) {
  if (p_source.size() != p_target.size()) {
    return absl::InvalidArgumentError(absl::StrCat("alignment: ", p_source.size(),
                                                   " source points but ", p_target.size(),
                                                   " target points"));
  }
  if (p_source.size() < 3) {
    return absl::InvalidArgumentError(absl::StrCat(
        "alignment needs at least 3 point pairs, got ", p_source.size()));
  }
  const Eigen::Index n = static_cast<Eigen::Index>(p_source.size());
  Eigen::Matrix3Xd source(3, n);
  Eigen::Matrix3Xd target(3, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    source.col(i) = p_source[i];
    target.col(i) = p_target[i];
  }
  if (estimate_scale &&
      (source.colwise() - source.rowwise().mean()).squaredNorm() <= 1e-24 * n) {
    return absl::InvalidArgumentError("alignment with scale: all source points coincide");
  }
  const Eigen::Matrix4d target_from_source = Eigen::umeyama(source, target, estimate_scale);
  SimilarityTransform result;
  const Eigen::Matrix3d scaled_rotation = target_from_source.topLeftCorner<3, 3>();
  result.scale = estimate_scale ? std::cbrt(scaled_rotation.determinant()) : 1.0;
  result.target_from_source = Rigid3d(Eigen::Quaterniond(scaled_rotation / result.scale),
                                      target_from_source.topRightCorner<3, 1>());
  return result;
}

}  // namespace a3d

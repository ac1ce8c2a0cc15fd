#include "core/geometry/pose_conventions.h"

#include <cmath>

#include "absl/strings/str_cat.h"

namespace a3d {

absl::StatusOr<Rigid3d> RigidFromTum(const std::array<double, 7>& v) {
  for (double x : v) {
    if (!std::isfinite(x)) return absl::InvalidArgumentError("pose has a non-finite value");
  }
  const Eigen::Quaterniond rotation(v[6], v[3], v[4], v[5]);  // Eigen takes w first
  const double norm = rotation.norm();
  if (std::abs(norm - 1.0) > 1e-3) {
    return absl::InvalidArgumentError(
        absl::StrCat("quaternion (qx qy qz qw) has norm ", norm, ", expected 1"));
  }
  return Rigid3d(rotation, Eigen::Vector3d(v[0], v[1], v[2]));
}

std::array<double, 7> RigidToTum(const Rigid3d& world_from_camera) {
  const Eigen::Quaterniond& q = world_from_camera.rotation;
  const Eigen::Vector3d& t = world_from_camera.translation;
  return {t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w()};
}

}  // namespace a3d

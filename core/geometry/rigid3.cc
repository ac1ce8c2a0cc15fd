#include "core/geometry/rigid3.h"

#include <cmath>

namespace a3d {

Rigid3d Rigid3d::FromMatrix(const Eigen::Matrix4d& b_from_a) {
  const Eigen::Matrix3d rotation_matrix = b_from_a.topLeftCorner<3, 3>();
  return Rigid3d(Eigen::Quaterniond(rotation_matrix), b_from_a.topRightCorner<3, 1>());
}

Eigen::Matrix4d Rigid3d::ToMatrix() const {
  Eigen::Matrix4d matrix = Eigen::Matrix4d::Identity();
  matrix.topLeftCorner<3, 3>() = rotation.toRotationMatrix();
  matrix.topRightCorner<3, 1>() = translation;
  return matrix;
}

Eigen::Matrix<double, 3, 4> Rigid3d::ToMatrix3x4() const { return ToMatrix().topRows<3>(); }

Rigid3d Rigid3d::Inverse() const {
  const Eigen::Quaterniond inverse_rotation = rotation.conjugate();
  return Rigid3d(inverse_rotation, -(inverse_rotation * translation));
}

double RotationDistanceDeg(const Rigid3d& a, const Rigid3d& b) {
  return a.rotation.angularDistance(b.rotation) * 180.0 / M_PI;
}

double TranslationDistance(const Rigid3d& a, const Rigid3d& b) {
  return (a.translation - b.translation).norm();
}

Eigen::Vector3d RotationVector(const Eigen::Quaterniond& rotation) {
  Eigen::Quaterniond unit = rotation.normalized();
  if (unit.w() < 0) unit.coeffs() *= -1;  // the shorter way round
  const Eigen::AngleAxisd axis_angle(unit);
  return axis_angle.axis() * axis_angle.angle();
}

Eigen::Quaterniond RotationFromVector(const Eigen::Vector3d& rotation_vector) {
  const double angle = rotation_vector.norm();
  if (angle < 1e-15) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, rotation_vector / angle));
}

Rigid3d Interpolate(const Rigid3d& a, const Rigid3d& b, double t) {
  return Rigid3d(a.rotation.slerp(t, b.rotation), (1.0 - t) * a.translation + t * b.translation);
}

}  // namespace a3d

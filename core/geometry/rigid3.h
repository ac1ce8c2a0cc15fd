#pragma once
// Rigid transforms with explicit frames. A `Rigid3d` named `b_from_a` maps points expressed
// in frame a to frame b:  p_b = b_from_a * p_a.  Compose with matching inner frames:
//   world_from_camera = world_from_rig * rig_from_camera.

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace a3d {

struct Rigid3d {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();  // unit, b_from_a
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();         // origin of a, in b

  Rigid3d() = default;
  Rigid3d(const Eigen::Quaterniond& rotation_b_from_a, const Eigen::Vector3d& translation_in_b)
      : rotation(rotation_b_from_a.normalized()), translation(translation_in_b) {}

  static Rigid3d Identity() { return Rigid3d(); }
  // From a 3x4 or the top of a 4x4 matrix [R | t]; R is re-orthonormalised via quaternion.
  static Rigid3d FromMatrix(const Eigen::Matrix4d& b_from_a);

  Eigen::Matrix4d ToMatrix() const;
  Eigen::Matrix<double, 3, 4> ToMatrix3x4() const;
  Rigid3d Inverse() const;

  Eigen::Vector3d operator*(const Eigen::Vector3d& p_a) const {
    return rotation * p_a + translation;
  }
  // (c_from_b * b_from_a) = c_from_a
  Rigid3d operator*(const Rigid3d& b_from_a) const {
    return Rigid3d(rotation * b_from_a.rotation, rotation * b_from_a.translation + translation);
  }
};

// Angle of the relative rotation between two transforms, in degrees.
double RotationDistanceDeg(const Rigid3d& a, const Rigid3d& b);
// Distance between the translations of two transforms (units of the translations).
double TranslationDistance(const Rigid3d& a, const Rigid3d& b);

// The rotation vector (axis times angle in radians, the shorter way round) of a rotation, and
// back: the logarithm and exponential maps of SO(3), for angular velocities.
Eigen::Vector3d RotationVector(const Eigen::Quaterniond& rotation);
Eigen::Quaterniond RotationFromVector(const Eigen::Vector3d& rotation_vector);

// Interpolates between poses: slerp for rotation, linear for translation; t in [0, 1].
Rigid3d Interpolate(const Rigid3d& a, const Rigid3d& b, double t);

}  // namespace a3d

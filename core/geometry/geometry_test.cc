#include <cmath>

#include "core/geometry/pose_conventions.h"
#include "core/geometry/rigid3.h"
#include "gtest/gtest.h"

namespace a3d {
namespace {

Rigid3d MakeTransform(double angle_rad, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(angle_rad, axis.normalized())), t);
}

TEST(Rigid3d, InverseComposesToIdentity) {
  const Rigid3d world_from_camera = MakeTransform(0.7, {1, 2, 3}, {0.5, -1, 2});
  const Rigid3d identity = world_from_camera * world_from_camera.Inverse();
  EXPECT_LT(identity.translation.norm(), 1e-12);
  EXPECT_LT(identity.rotation.angularDistance(Eigen::Quaterniond::Identity()), 1e-12);
}

TEST(Rigid3d, RotationVectorAndBackTakeTheShorterWay) {
  const Eigen::Vector3d v(0.3, -0.2, 0.5);
  EXPECT_LT((RotationVector(RotationFromVector(v)) - v).norm(), 1e-12);
  // The same rotation with its quaternion negated: still the short rotation vector.
  Eigen::Quaterniond negated = RotationFromVector(v);
  negated.coeffs() *= -1;
  EXPECT_LT((RotationVector(negated) - v).norm(), 1e-12);
  EXPECT_EQ(RotationVector(Eigen::Quaterniond::Identity()), Eigen::Vector3d::Zero());
  EXPECT_TRUE(RotationFromVector(Eigen::Vector3d::Zero()).isApprox(Eigen::Quaterniond::Identity()));
}

TEST(Rigid3d, KnownValueRotationAboutZ) {
  // 90 degrees about z, then shift by (1, 0, 0): x axis -> y axis, plus the shift.
  const Rigid3d b_from_a = MakeTransform(M_PI / 2, {0, 0, 1}, {1, 0, 0});
  const Eigen::Vector3d p_b = b_from_a * Eigen::Vector3d(1, 0, 0);
  EXPECT_NEAR(p_b.x(), 1.0, 1e-12);
  EXPECT_NEAR(p_b.y(), 1.0, 1e-12);
  EXPECT_NEAR(p_b.z(), 0.0, 1e-12);
}

TEST(Rigid3d, CompositionMatchesMatrixProduct) {
  const Rigid3d c_from_b = MakeTransform(0.3, {0, 1, 0}, {1, 2, 3});
  const Rigid3d b_from_a = MakeTransform(-1.1, {1, 0, 1}, {-2, 0.5, 0});
  const Eigen::Matrix4d expected = c_from_b.ToMatrix() * b_from_a.ToMatrix();
  EXPECT_LT(((c_from_b * b_from_a).ToMatrix() - expected).norm(), 1e-12);
  const Eigen::Vector3d p_a(0.3, -0.2, 4.0);
  EXPECT_LT(((c_from_b * b_from_a) * p_a - c_from_b * (b_from_a * p_a)).norm(), 1e-12);
}

TEST(Rigid3d, MatrixRoundTrip) {
  const Rigid3d pose = MakeTransform(2.0, {0.2, -0.4, 1}, {3, 4, 5});
  const Rigid3d back = Rigid3d::FromMatrix(pose.ToMatrix());
  EXPECT_LT(RotationDistanceDeg(pose, back), 1e-9);
  EXPECT_LT(TranslationDistance(pose, back), 1e-12);
}

TEST(Rigid3d, DistancesAndInterpolation) {
  const Rigid3d a;
  const Rigid3d b = MakeTransform(M_PI / 2, {0, 0, 1}, {2, 0, 0});
  EXPECT_NEAR(RotationDistanceDeg(a, b), 90.0, 1e-9);
  EXPECT_NEAR(TranslationDistance(a, b), 2.0, 1e-12);
  const Rigid3d mid = Interpolate(a, b, 0.5);
  EXPECT_NEAR(RotationDistanceDeg(a, mid), 45.0, 1e-9);
  EXPECT_NEAR(mid.translation.x(), 1.0, 1e-12);
}

TEST(PoseConventions, TumRoundTripAndKnownValue) {
  // First line of ICL pose.txt in ../shared/data (camera-to-world, tx ty tz qx qy qz qw).
  const std::array<double, 7> tum{0.000466347, 0.00895357, -2.24935, -0.00101358,
                                  0.00052453,  -0.000231475, 0.999999};
  const auto world_from_camera = RigidFromTum(tum);
  ASSERT_TRUE(world_from_camera.ok()) << world_from_camera.status();
  // The camera centre in the world is the translation.
  const Eigen::Vector3d centre = *world_from_camera * Eigen::Vector3d::Zero();
  EXPECT_NEAR(centre.z(), -2.24935, 1e-12);
  const std::array<double, 7> back = RigidToTum(*world_from_camera);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(back[i], tum[i], 1e-12);
  // Quaternion sign is free; compare rotations.
  EXPECT_LT(RotationDistanceDeg(*RigidFromTum(back), *world_from_camera), 1e-9);
}

TEST(PoseConventions, RejectsBadQuaternionsAndNaN) {
  EXPECT_FALSE(RigidFromTum({0, 0, 0, 0, 0, 0, 2}).ok());
  EXPECT_FALSE(RigidFromTum({0, 0, NAN, 0, 0, 0, 1}).ok());
}

}  // namespace
}  // namespace a3d

#include "core/eval/trajectory_metrics.h"

#include <cmath>
#include <random>

#include "core/eval/alignment.h"
#include "core/eval/localization_metrics.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace a3d {
namespace {

using ::testing::HasSubstr;

// A smooth 3D path (a helix with a varying heading) sampled at 30 Hz.
std::vector<TimedPose> HelixTrajectory(int count) {
  std::vector<TimedPose> poses;
  for (int i = 0; i < count; ++i) {
    const double s = 0.01 * i;
    const Eigen::Vector3d p(2.0 * std::cos(s), 2.0 * std::sin(s), 0.05 * s + 0.3 * std::sin(3 * s));
    const Eigen::Quaterniond q(Eigen::AngleAxisd(s + 0.4, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(0.2 * std::sin(2 * s), Eigen::Vector3d::UnitX()));
    poses.push_back(TimedPose{1'000'000'000 + int64_t{i} * 33'333'333, Rigid3d(q, p)});
  }
  return poses;
}

Rigid3d SomeRigidTransform() {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, -2, 0.5).normalized())),
                 Eigen::Vector3d(3.0, -1.5, 0.25));
}

TEST(AlignPointSetsTest, RecoversRotationTranslationAndScale) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uniform(-5, 5);
  std::vector<Eigen::Vector3d> source;
  for (int i = 0; i < 50; ++i) source.emplace_back(uniform(rng), uniform(rng), uniform(rng));
  const Rigid3d target_from_source = SomeRigidTransform();
  for (const double scale : {1.0, 2.5}) {
    std::vector<Eigen::Vector3d> target;
    for (const Eigen::Vector3d& p : source) {
      target.push_back(scale * (target_from_source.rotation * p) + target_from_source.translation);
    }
    const SimilarityTransform found = AlignPointSets(source, target, scale != 1.0).value();
    EXPECT_NEAR(found.scale, scale, 1e-12);
    EXPECT_LT(RotationDistanceDeg(found.target_from_source, target_from_source), 1e-9);
    EXPECT_LT((found.target_from_source.translation - target_from_source.translation).norm(), 1e-9);
    EXPECT_LT((found * source[3] - target[3]).norm(), 1e-9);
  }
}

TEST(AlignPointSetsTest, RejectsTooFewOrMismatchedPoints) {
  const std::vector<Eigen::Vector3d> two = {Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX()};
  EXPECT_FALSE(AlignPointSets(two, two, false).ok());
  const std::vector<Eigen::Vector3d> same(5, Eigen::Vector3d::Ones());
  EXPECT_FALSE(AlignPointSets(same, same, true).ok());
  EXPECT_FALSE(AlignPointSets(same, two, false).ok());
}

TEST(TrajectoryErrorsTest, RigidlyMovedTrajectoryHasZeroError) {
  const std::vector<TimedPose> truth = HelixTrajectory(1500);  // ~30 m of path
  std::vector<TimedPose> moved = truth;
  for (TimedPose& pose : moved) pose.world_from_camera = SomeRigidTransform() * pose.world_from_camera;
  const TrajectoryErrors errors = ComputeTrajectoryErrors(moved, truth).value();
  EXPECT_EQ(errors.associated_poses, 1500);
  EXPECT_LT(errors.ate_rmse_m, 1e-9);
  EXPECT_LT(errors.ate_max_m, 1e-9);
  ASSERT_TRUE(errors.rpe_trans_m_per_m.has_value());
  EXPECT_GT(errors.rpe_pairs, 1000);
  EXPECT_LT(*errors.rpe_trans_m_per_m, 1e-9);
  EXPECT_LT(*errors.rpe_rot_deg_per_m, 1e-7);
}

TEST(TrajectoryErrorsTest, ScaledTrajectoryNeedsTheScaleFlag) {
  const std::vector<TimedPose> truth = HelixTrajectory(600);
  std::vector<TimedPose> scaled = truth;
  for (TimedPose& pose : scaled) pose.world_from_camera.translation *= 0.5;
  EXPECT_GT(ComputeTrajectoryErrors(scaled, truth).value().ate_rmse_m, 0.1);
  TrajectoryErrorOptions options;
  options.estimate_scale = true;
  const TrajectoryErrors errors = ComputeTrajectoryErrors(scaled, truth, options).value();
  EXPECT_NEAR(errors.truth_from_estimate.scale, 2.0, 1e-9);
  EXPECT_LT(errors.ate_rmse_m, 1e-9);
  EXPECT_LT(*errors.rpe_trans_m_per_m, 1e-9);
}

TEST(TrajectoryErrorsTest, GaussianNoiseGivesSigmaTimesSqrt3) {
  constexpr double kSigmaM = 0.02;
  const std::vector<TimedPose> truth = HelixTrajectory(10000);
  std::vector<TimedPose> noisy = truth;
  std::mt19937 rng(42);
  std::normal_distribution<double> noise(0.0, kSigmaM);
  for (TimedPose& pose : noisy) {
    pose.world_from_camera.translation += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  }
  const TrajectoryErrors errors = ComputeTrajectoryErrors(noisy, truth).value();
  EXPECT_NEAR(errors.ate_rmse_m, kSigmaM * std::sqrt(3.0), 0.05 * kSigmaM * std::sqrt(3.0));
}

TEST(TrajectoryErrorsTest, RpeOfAConstantDriftIsTheDriftRate) {
  // Straight 10 m line along x; the estimate travels 1 % too far: 0.01 m per metre.
  std::vector<TimedPose> truth;
  std::vector<TimedPose> estimated;
  for (int i = 0; i <= 1000; ++i) {
    truth.push_back({int64_t{i} * 10'000'000, Rigid3d(Eigen::Quaterniond::Identity(),
                                                      Eigen::Vector3d(0.01 * i, 0, 0))});
    estimated.push_back({int64_t{i} * 10'000'000, Rigid3d(Eigen::Quaterniond::Identity(),
                                                          Eigen::Vector3d(0.0101 * i, 0, 0))});
  }
  const TrajectoryErrors errors = ComputeTrajectoryErrors(estimated, truth).value();
  EXPECT_NEAR(*errors.rpe_trans_m_per_m, 0.01, 1e-9);
  EXPECT_NEAR(*errors.rpe_rot_deg_per_m, 0.0, 1e-9);
}

TEST(TrajectoryErrorsTest, ShortPathHasNoRpe) {
  const TrajectoryErrors errors =
      ComputeTrajectoryErrors(HelixTrajectory(20), HelixTrajectory(20)).value();
  EXPECT_FALSE(errors.rpe_trans_m_per_m.has_value());  // 0.4 m of path
  EXPECT_EQ(errors.rpe_pairs, 0);
}

TEST(AssociatePosesTest, NearestWithin10MsOneToOne) {
  const std::vector<TimedPose> truth = HelixTrajectory(10);  // every 33.3 ms
  std::vector<TimedPose> estimated;
  for (int64_t offset_ns : {-9'000'000, 9'000'000}) {
    estimated.push_back({truth[2].timestamp_ns + offset_ns, truth[2].world_from_camera});
  }
  estimated.push_back({truth[5].timestamp_ns + 11'000'000, truth[5].world_from_camera});
  const std::vector<AssociatedPose> pairs = AssociatePoses(estimated, truth);
  ASSERT_EQ(pairs.size(), 1u);  // the second is a duplicate of true pose 2, the third too far
  EXPECT_EQ(pairs[0].true_index, 2);
}

TEST(TrajectoryErrorsTest, TooFewAssociatedPosesIsAnError) {
  std::vector<TimedPose> estimated = HelixTrajectory(10);
  for (TimedPose& pose : estimated) pose.timestamp_ns += 500'000'000;
  const absl::StatusOr<TrajectoryErrors> errors =
      ComputeTrajectoryErrors(estimated, HelixTrajectory(10));
  ASSERT_FALSE(errors.ok());
  EXPECT_THAT(std::string(errors.status().message()), HasSubstr("at least 3"));
}

TEST(LocalizationMetricsTest, RateAndErrorsOfLocalizedFrames) {
  const std::vector<TimedPose> truth = HelixTrajectory(100);
  std::vector<TimedPose> estimated;
  for (int i = 0; i < 100; i += 4) estimated.push_back(truth[i]);  // 25 frames
  estimated[3].world_from_camera.translation.z() += 0.1;
  const LocalizationMetrics metrics = ComputeLocalizationMetrics(estimated, truth);
  EXPECT_EQ(metrics.localized_frames, 25);
  EXPECT_DOUBLE_EQ(metrics.Rate(), 0.25);
  EXPECT_NEAR(*std::max_element(metrics.position_error_m.begin(), metrics.position_error_m.end()),
              0.1, 1e-12);
}

}  // namespace
}  // namespace a3d

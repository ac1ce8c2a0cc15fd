#include "core/eval/gaze_metrics.h"

#include <cmath>

#include "gtest/gtest.h"

namespace a3d {
namespace {

constexpr double kDegPerRad = 180.0 / M_PI;

GazeTruthSample Truth(int64_t t, GazeEventType event, std::optional<Eigen::Vector3d> p_hit,
                      int roi = -1) {
  GazeTruthSample sample;
  sample.timestamp_ns = t;
  sample.event = event;
  sample.p_eye_world = Eigen::Vector3d(1, 2, 0);
  sample.p_hit_world = p_hit;
  sample.roi_id = roi;
  return sample;
}

TEST(AngleSeenFromDegTest, KnownAngles) {
  const Eigen::Vector3d eye(1, 1, 1);
  EXPECT_NEAR(AngleSeenFromDeg(eye, eye + Eigen::Vector3d(0, 0, 2), eye + Eigen::Vector3d(3, 0, 0)),
              90.0, 1e-12);
  EXPECT_DOUBLE_EQ(AngleSeenFromDeg(eye, eye + Eigen::Vector3d(0, 0, 2), eye + Eigen::Vector3d(0, 0, 5)),
                   0.0);
  EXPECT_DOUBLE_EQ(AngleSeenFromDeg(eye, eye, eye + Eigen::Vector3d(0, 0, 5)), 0.0);
}

TEST(GazeErrorsTest, ConstructedCaseGivesTheKnownAngleAndDistance) {
  // Eye at (1, 2, 0), true point 2 m ahead along +z; the mapped point is displaced
  // sideways by 2 tan(1 deg): 1 degree, 2 tan(1 deg) m.
  const Eigen::Vector3d p_true(1, 2, 2);
  const double offset_m = 2.0 * std::tan(1.0 / kDegPerRad);
  const std::vector<GazeTruthSample> truth = {
      Truth(10, GazeEventType::kFixation, p_true, 4),
      Truth(20, GazeEventType::kFixation, p_true, 4),
      Truth(30, GazeEventType::kBlink, p_true, 4),       // blinks are not scored
      Truth(40, GazeEventType::kSaccade, std::nullopt),  // the true ray hits nothing
      Truth(50, GazeEventType::kPursuit, p_true, 4)};    // not mapped
  const Eigen::Vector3d p_mapped = p_true + Eigen::Vector3d(offset_m, 0, 0);
  const std::vector<GazeHit> results = {
      {10, p_mapped, 0, 4}, {20, p_true, 0, 4}, {30, p_mapped, 0, 4},
      {40, p_mapped, 0, 7}, {50, std::nullopt, -1, -1}, {60, p_true, 0, 4}};
  const GazeErrors errors = ComputeGazeErrors(truth, results);
  ASSERT_EQ(errors.angular_error_deg.size(), 2u);
  EXPECT_NEAR(errors.angular_error_deg[0], 1.0, 1e-9);
  EXPECT_NEAR(errors.angular_error_deg[1], 0.0, 1e-12);
  EXPECT_NEAR(errors.euclidean_error_m[0], offset_m, 1e-12);
  EXPECT_EQ(errors.true_hits, 3);  // 10, 20, 50
  EXPECT_EQ(errors.result_unmatched, 1);  // 60
  EXPECT_EQ(errors.roi_compared, 4);      // 10, 20, 40, 50
  EXPECT_EQ(errors.roi_agreeing, 2);      // 10, 20
}

TEST(GazeErrorsTest, ResultPointsAreMappedIntoTheTrueFrame) {
  const Eigen::Vector3d p_true(1, 2, 2);
  SimilarityTransform truth_from_results;
  truth_from_results.target_from_source.translation = Eigen::Vector3d(0, 0, 1);
  const GazeErrors errors = ComputeGazeErrors({Truth(10, GazeEventType::kFixation, p_true)},
                                              {{10, Eigen::Vector3d(1, 2, 1), -1, -1}},
                                              truth_from_results);
  ASSERT_EQ(errors.euclidean_error_m.size(), 1u);
  EXPECT_DOUBLE_EQ(errors.euclidean_error_m[0], 0.0);
}

TEST(GazeErrorsTest, AddPoolsParticipants) {
  GazeErrors a;
  a.true_hits = 2;
  a.angular_error_deg = {1.0};
  GazeErrors b;
  b.true_hits = 3;
  b.angular_error_deg = {2.0, 3.0};
  a.Add(b);
  EXPECT_EQ(a.true_hits, 5);
  EXPECT_EQ(a.angular_error_deg, (std::vector<double>{1.0, 2.0, 3.0}));
}

}  // namespace
}  // namespace a3d

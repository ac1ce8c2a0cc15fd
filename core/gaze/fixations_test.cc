// The fixation filters on hand-made 100 Hz sequences of world gaze directions.

#include "core/gaze/fixations.h"

#include <cmath>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace a3d::gaze {
namespace {

constexpr int64_t kStepNs = 10'000'000;  // 100 Hz

// The direction `yaw_deg` to the left of +z (rotation about y).
Eigen::Vector3d Yaw(double yaw_deg) {
  return Eigen::AngleAxisd(yaw_deg * M_PI / 180.0, Eigen::Vector3d::UnitY()) * Eigen::Vector3d::UnitZ();
}

// A sequence built piece by piece: holds (fixations) and constant-speed sweeps (saccades).
class Sequence {
 public:
  Sequence& Hold(double yaw_deg, int samples) {
    for (int i = 0; i < samples; ++i) Add(yaw_deg, true);
    return *this;
  }
  Sequence& Sweep(double to_yaw_deg, double speed_deg_s) {
    const double step = speed_deg_s * 1e-9 * kStepNs * (to_yaw_deg > yaw_ ? 1 : -1);
    while (std::abs(to_yaw_deg - yaw_) > std::abs(step)) Add(yaw_ + step, true);
    return *this;
  }
  Sequence& Invalid(int samples) {
    for (int i = 0; i < samples; ++i) Add(yaw_, false);
    return *this;
  }
  int size() const { return static_cast<int>(samples_.size()); }
  const std::vector<DirectionSample>& samples() const { return samples_; }

 private:
  void Add(double yaw_deg, bool valid) {
    yaw_ = yaw_deg;
    samples_.push_back({static_cast<int64_t>(samples_.size()) * kStepNs, valid, valid ? Yaw(yaw_deg) : Eigen::Vector3d::Zero()});
  }
  double yaw_ = 0;
  std::vector<DirectionSample> samples_;
};

TEST(Ivt, TwoFixationsAroundASaccadeWithTheirOnsets) {
  Sequence s;
  s.Hold(0, 30).Sweep(20, 400);  // 300 ms still, a 20 deg saccade at 400 deg/s (50 ms)
  const int second_onset = s.size();
  s.Hold(20, 30);
  const std::vector<Fixation> fixations = DetectFixationsIvt(s.samples(), {});
  ASSERT_EQ(fixations.size(), 2u);
  EXPECT_EQ(fixations[0].first_sample, 0);
  EXPECT_NEAR(fixations[0].last_sample, 29, 1);
  EXPECT_NEAR(fixations[1].first_sample, second_onset, 1);
  EXPECT_EQ(fixations[1].last_sample, s.size() - 1);
  EXPECT_LT(AngleDeg(fixations[1].mean_direction_world, Yaw(20)), 0.1);
}

TEST(Ivt, ShortGapsAreFilledLongOnesEndTheFixation) {
  Sequence filled;
  filled.Hold(5, 20).Invalid(5).Hold(5, 20);  // 50 ms blink-like gap
  EXPECT_EQ(DetectFixationsIvt(filled.samples(), {}).size(), 1u);
  Sequence split;
  split.Hold(5, 20).Invalid(20).Hold(5, 20);  // 200 ms: a real loss
  const std::vector<Fixation> fixations = DetectFixationsIvt(split.samples(), {});
  ASSERT_EQ(fixations.size(), 2u);
  EXPECT_LE(fixations[0].last_sample, 19);
  EXPECT_GE(fixations[1].first_sample, 40);
}

TEST(Ivt, AdjacentFixationsMergeAndShortOnesAreDropped) {
  // A 0.4 deg step within one 10 ms sample: 40 deg/s with a one-sample velocity window,
  // so the samples either side are two fixations, 0.4 deg (under 0.5) and 20 ms apart.
  Sequence s;
  s.Hold(0, 20).Hold(0.4, 20);
  IvtOptions options;
  options.velocity_window_ms = 10;
  const std::vector<Fixation> merged = DetectFixationsIvt(s.samples(), options);
  ASSERT_EQ(merged.size(), 1u);
  EXPECT_EQ(merged[0].first_sample, 0);
  EXPECT_EQ(merged[0].last_sample, 39);
  options.merge_adjacent = false;
  EXPECT_EQ(DetectFixationsIvt(s.samples(), options).size(), 2u);

  Sequence brief;
  brief.Hold(0, 4).Sweep(15, 400).Hold(15, 30);  // 40 ms at the start: under 60 ms
  const std::vector<Fixation> kept = DetectFixationsIvt(brief.samples(), {});
  ASSERT_EQ(kept.size(), 1u);
  EXPECT_LT(AngleDeg(kept[0].mean_direction_world, Yaw(15)), 0.1);
}

// The head turns at 40 deg/s while the eyes hold a point: in the scene camera the gaze moves
// at 40 deg/s (over the threshold), in the world it stands still. One fixation in world
// directions, none in camera directions.
TEST(Ivt, VestibuloOcularCompensationKeepsTheFixationWhole) {
  std::vector<DirectionSample> world, camera;
  for (int i = 0; i < 50; ++i) {
    const double head_yaw_deg = 40.0 * i * 1e-9 * kStepNs;
    const Eigen::Vector3d world_direction = Yaw(10);
    world.push_back({i * kStepNs, true, world_direction});
    const Eigen::AngleAxisd camera_from_world(-head_yaw_deg * M_PI / 180, Eigen::Vector3d::UnitY());
    camera.push_back({i * kStepNs, true, camera_from_world * world_direction});
  }
  const std::vector<Fixation> in_world = DetectFixationsIvt(world, {});
  ASSERT_EQ(in_world.size(), 1u);
  EXPECT_EQ(in_world[0].first_sample, 0);
  EXPECT_EQ(in_world[0].last_sample, 49);
  EXPECT_TRUE(DetectFixationsIvt(camera, {}).empty());
}

TEST(Idt, DispersionAndDurationBounds) {
  Sequence s;
  s.Hold(0, 15).Sweep(10, 300).Hold(10, 5).Sweep(20, 300).Hold(20, 40);
  // 150 ms at 0 deg: a fixation; 50 ms at 10 deg: under 80 ms, none; 400 ms at 20 deg:
  // longer than 220 ms, so it comes out as consecutive pieces of at most 220 ms.
  const std::vector<Fixation> fixations = DetectFixationsIdt(s.samples(), {});
  ASSERT_GE(fixations.size(), 3u);
  EXPECT_EQ(fixations[0].first_sample, 0);
  EXPECT_LT(AngleDeg(fixations[0].mean_direction_world, Yaw(0)), 0.5);
  for (size_t i = 1; i < fixations.size(); ++i) {
    EXPECT_LT(AngleDeg(fixations[i].mean_direction_world, Yaw(20)), 1.0) << i;
    EXPECT_LE(fixations[i].duration_ms(), 220.0 + 1e-9);
    EXPECT_GE(fixations[i].duration_ms(), 80.0 - 1e-9);
  }
  IdtOptions wide;
  wide.max_dispersion_deg = 30;
  wide.max_duration_ms = 1e9;
  EXPECT_EQ(DetectFixationsIdt(s.samples(), wide).size(), 1u) << "30 deg covers the whole sequence";
}

TEST(Fixations, NoValidSamplesNoFixations) {
  Sequence s;
  s.Invalid(50);
  EXPECT_TRUE(DetectFixationsIvt(s.samples(), {}).empty());
  EXPECT_TRUE(DetectFixationsIdt(s.samples(), {}).empty());
  EXPECT_TRUE(DetectFixationsIvt({}, {}).empty());
}

}  // namespace
}  // namespace a3d::gaze

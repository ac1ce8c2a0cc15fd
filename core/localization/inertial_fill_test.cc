#include "core/localization/inertial_fill.h"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <random>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "core/importers/importer.h"
#include "core/sim/imu_model.h"
#include "core/sim/trajectories.h"
#include "tests/support/test_support.h"

namespace a3d::localization {
namespace {

using ::testing::HasSubstr;

constexpr int64_t kS = 1'000'000'000;
constexpr double kDegPerRad = 180.0 / M_PI;
constexpr double kFps = 24;

// A participant walking along world +x at 0.8 m/s and looking around (yaw, pitch, roll as
// sums of sines, up to about 60 deg/s), sampled at 200 Hz; world z up.
sim::PoseTrack WalkingHead(double seconds, bool turning = true) {
  Eigen::Matrix3d level;  // camera facing +x: x right = -y, y down = -z, z forward = +x
  level << 0, 0, 1,  //
      -1, 0, 0,      //
      0, -1, 0;
  std::vector<TimedPose> samples;
  for (int k = 0; k <= seconds * 200; ++k) {
    const double t = k / 200.0;
    const double a = turning ? 1.0 : 0.0;
    const double yaw = a * (0.7 * std::sin(0.6 * t) + 0.3 * std::sin(1.7 * t + 1));
    const double pitch = a * 0.25 * std::sin(0.9 * t + 0.5);
    const double roll = a * 0.05 * std::sin(1.3 * t);
    const Eigen::Matrix3d rotation = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() * level *
                                     Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitX()).toRotationMatrix() *
                                     Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const Eigen::Vector3d position(0.8 * t + 0.2 * std::sin(0.5 * t), 0.3 * std::sin(0.4 * t),
                                   1.6 + 0.02 * std::sin(2 * M_PI * 1.8 * t));
    samples.push_back({kS + k * 5'000'000, Rigid3d(Eigen::Quaterniond(rotation), position)});
  }
  return sim::PoseTrack(samples);
}

// The model's frame is not the world's: SLAM fixes it arbitrarily (and metric).
Rigid3d ModelFromWorld() {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.6, Eigen::Vector3d(1, 2, 3).normalized())),
                 Eigen::Vector3d(3, -1, 0.5));
}

struct Fixture {
  sim::PoseTrack head;
  std::vector<FrameLocalization> frames;  // vision: the truth plus noise, in the model's frame
  std::vector<Rigid3d> truth;             // model frame
  std::vector<ImuSample> imu;
};

// Frames at 24 fps over `seconds`; vision localizes them with 3 mm and 0.1 deg of noise,
// except those in [lost_from_s, lost_to_s) (from the track's start).
Fixture MakeFixture(double seconds, double lost_from_s, double lost_to_s, bool turning = true) {
  Fixture f;
  f.head = WalkingHead(seconds + 0.1, turning);
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 1.0);
  for (int i = 0; i < seconds * kFps; ++i) {
    const int64_t t = kS + std::llround(i * 1e9 / kFps);
    const Rigid3d truth = ModelFromWorld() * f.head.Pose(t);
    f.truth.push_back(truth);
    FrameLocalization frame;
    frame.timestamp_ns = t;
    const double s = (i / kFps);
    if (s >= lost_from_s && s < lost_to_s) {
      f.frames.push_back(frame);
      continue;
    }
    const Eigen::Vector3d rotation_noise(noise(rng), noise(rng), noise(rng));
    frame.status = FrameStatus::kTracked;
    frame.inliers = 200;
    frame.world_from_camera =
        Rigid3d(truth.rotation * Eigen::Quaterniond(Eigen::AngleAxisd(0.1 / kDegPerRad * rotation_noise.norm(),
                                                                       rotation_noise.normalized())),
                truth.translation + 0.003 * Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
    f.frames.push_back(frame);
  }
  sim::ImuOptions imu_options;  // the simulator's consumer-grade noise and bias
  imu_options.seed = 3;
  const ExtraStream stream = sim::SimulateImu(imu_options, f.head, kS - kS / 10, kS + std::llround(seconds * 1e9));
  absl::StatusOr<ImuSamples> samples = ImuSamplesFromStream(stream);
  EXPECT_TRUE(samples.ok()) << samples.status();
  if (samples.ok()) f.imu = samples->samples;
  return f;
}

// Vision's last `count` frames before `first_lost` drift away, linearly up to `final_deg`
// about y (flow degrading into a loss).
void DriftIntoTheLoss(size_t first_lost, size_t count, double final_deg, Fixture* f) {
  for (size_t k = 1; k <= count; ++k) {
    FrameLocalization& frame = f->frames[first_lost - k];
    const double drift_deg = final_deg * static_cast<double>(count + 1 - k) / static_cast<double>(count);
    frame.world_from_camera.rotation =
        frame.world_from_camera.rotation * Eigen::Quaterniond(Eigen::AngleAxisd(drift_deg / kDegPerRad, Eigen::Vector3d::UnitY()));
  }
}

TEST(InertialFillTest, CalibrationFindsTheImuAxesAndGravityInTheModelsFrame) {
  const Fixture f = MakeFixture(20, 100, 100);
  absl::StatusOr<ImuCalibration> calibration = CalibrateImu(f.frames, f.imu, InertialFillOptions());
  ASSERT_TRUE(calibration.ok()) << calibration.status();
  const Eigen::Quaterniond truth = sim::CameraFromImu(sim::ImuOptions());
  EXPECT_LT(calibration->camera_from_imu.angularDistance(truth) * kDegPerRad, 0.5);
  const Eigen::Vector3d gravity_model = ModelFromWorld().rotation * Eigen::Vector3d(0, 0, -sim::kStandardGravityMS2);
  EXPECT_LT((calibration->gravity_world_m_s2 - gravity_model).norm(), 0.1) << calibration->gravity_world_m_s2.transpose();
  EXPECT_GT(calibration->rotation_windows, 300);
  EXPECT_GT(calibration->accel_windows, 50);
}

TEST(InertialFillTest, FillsALostStretchBetweenLocalizedFramesCloseToTheTruth) {
  const Fixture f = MakeFixture(20, 8, 12.5);  // 4.5 s lost, walking 3.6 m and turning
  std::vector<FrameLocalization> frames = f.frames;
  absl::StatusOr<InertialFillReport> report = FillLostFramesFromImu(&frames, f.imu, InertialFillOptions());
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_EQ(report->gaps.size(), 1u);
  EXPECT_TRUE(report->gaps[0].filled) << report->gaps[0].reason;
  EXPECT_EQ(report->filled_frames, 108);
  double max_position_error = 0, max_rotation_error_deg = 0, interpolation_error = 0;
  const size_t before = report->gaps[0].first_frame - 1, after = before + 109;
  for (size_t i = before + 1; i < after; ++i) {
    ASSERT_EQ(frames[i].status, FrameStatus::kTracked) << i;
    EXPECT_TRUE(frames[i].inertial);
    max_position_error = std::max(max_position_error, TranslationDistance(frames[i].world_from_camera, f.truth[i]));
    max_rotation_error_deg = std::max(max_rotation_error_deg, RotationDistanceDeg(frames[i].world_from_camera, f.truth[i]));
    // What a straight line between the two ends would give, for scale.
    const double s = static_cast<double>(i - before) / (after - before);
    interpolation_error = std::max(
        interpolation_error,
        TranslationDistance(Interpolate(frames[before].world_from_camera, frames[after].world_from_camera, s), f.truth[i]));
  }
  std::cout << "filled: max position error " << max_position_error << " m, rotation " << max_rotation_error_deg
            << " deg; a straight line between the ends: " << interpolation_error << " m\n";
  EXPECT_LT(max_position_error, 0.05);
  EXPECT_LT(max_rotation_error_deg, 0.5);
  EXPECT_GT(interpolation_error, 0.1) << "the walk is not a straight line, so the test means something";
  EXPECT_LT(max_position_error, interpolation_error / 3);
  EXPECT_LT(report->gaps[0].end_rotation_mismatch_deg, 1.0);
}

TEST(InertialFillTest, LeavesGapsWithoutALocalizedFrameOnEachSideOrTooLongLost) {
  const Fixture f = MakeFixture(20, 17, 30);  // lost to the end
  std::vector<FrameLocalization> frames = f.frames;
  absl::StatusOr<InertialFillReport> report = FillLostFramesFromImu(&frames, f.imu, InertialFillOptions());
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_EQ(report->gaps.size(), 1u);
  EXPECT_FALSE(report->gaps[0].filled);
  EXPECT_THAT(report->gaps[0].reason, HasSubstr("one side"));
  EXPECT_EQ(frames.back().status, FrameStatus::kLost);

  const Fixture g = MakeFixture(20, 6, 13);
  frames = g.frames;
  InertialFillOptions options;
  options.max_gap_s = 5;
  report = FillLostFramesFromImu(&frames, g.imu, options);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_FALSE(report->gaps[0].filled);
  EXPECT_THAT(report->gaps[0].reason, HasSubstr("longer than max_gap_s"));
  EXPECT_EQ(report->filled_frames, 0);
}

TEST(InertialFillTest, AnImuStreamThatStopsInsideTheGapFillsNothing) {
  Fixture f = MakeFixture(20, 8, 12.5);
  const int64_t stop_ns = kS + 10 * kS;  // the IMU stops 2 s into the 4.5 s gap
  f.imu.erase(std::remove_if(f.imu.begin(), f.imu.end(), [&](const ImuSample& s) { return s.timestamp_ns > stop_ns; }),
              f.imu.end());
  absl::StatusOr<InertialFillReport> report = FillLostFramesFromImu(&f.frames, f.imu, InertialFillOptions());
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_FALSE(report->gaps[0].filled);
  EXPECT_THAT(report->gaps[0].reason, HasSubstr("the IMU stream does not cover it"));
  EXPECT_EQ(f.frames[8 * 24 + 60].status, FrameStatus::kLost);
}

TEST(InertialFillTest, AWrongRelocalizationAfterTheGapIsNotBridgedOver) {
  Fixture f = MakeFixture(20, 8, 12.5);
  // Vision came back 10 deg off (a look-alike place): the gyroscope disagrees.
  const Rigid3d off(Eigen::Quaterniond(Eigen::AngleAxisd(10 / kDegPerRad, Eigen::Vector3d::UnitZ())),
                    Eigen::Vector3d(0.5, 0, 0));
  for (size_t i = 0; i < f.frames.size(); ++i) {
    if (f.frames[i].timestamp_ns >= kS + 12'500'000'000) f.frames[i].world_from_camera = off * f.frames[i].world_from_camera;
  }
  absl::StatusOr<InertialFillReport> report = FillLostFramesFromImu(&f.frames, f.imu, InertialFillOptions());
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_FALSE(report->gaps[0].filled);
  EXPECT_THAT(report->gaps[0].reason, HasSubstr("gyroscope misses the frame after it by"));
  EXPECT_EQ(report->filled_frames, 0);
}

TEST(InertialFillTest, VisionThatDriftedIntoTheLossIsReplacedNotTrusted) {
  Fixture f = MakeFixture(20, 8, 12.5);
  // Vision's last 8 frames before the loss drift away, to 5 deg (flow degrading into it).
  const size_t first_lost = 8 * 24;
  DriftIntoTheLoss(first_lost, 8, 5.0, &f);
  absl::StatusOr<InertialFillReport> report = FillLostFramesFromImu(&f.frames, f.imu, InertialFillOptions());
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_TRUE(report->gaps[0].filled) << report->gaps[0].reason;
  EXPECT_GE(report->gaps[0].replaced_frames, 2u);
  EXPECT_LE(report->gaps[0].replaced_frames, 8u);
  EXPECT_EQ(report->replaced_frames, static_cast<int>(report->gaps[0].replaced_frames));
  double max_rotation_error_deg = 0;
  for (size_t i = first_lost - report->gaps[0].replaced_frames; i < first_lost + 108; ++i) {
    EXPECT_TRUE(f.frames[i].inertial) << i;
    max_rotation_error_deg = std::max(max_rotation_error_deg, RotationDistanceDeg(f.frames[i].world_from_camera, f.truth[i]));
  }
  EXPECT_LT(max_rotation_error_deg, 3.0) << "the replaced frames are closer to the truth than vision's 5 deg";

  // With no room to start earlier, the gap stays lost and says why.
  Fixture g = MakeFixture(20, 8, 12.5);
  for (size_t k = 1; k <= 8; ++k) {
    g.frames[first_lost - k].world_from_camera.rotation =
        g.frames[first_lost - k].world_from_camera.rotation *
        Eigen::Quaterniond(Eigen::AngleAxisd(5.0 / kDegPerRad, Eigen::Vector3d::UnitY()));
  }
  InertialFillOptions no_replacing;
  no_replacing.max_replace_s = 0;
  report = FillLostFramesFromImu(&g.frames, g.imu, no_replacing);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_FALSE(report->gaps[0].filled);
  EXPECT_THAT(report->gaps[0].reason, HasSubstr("also from the frames up to 0.0 s before it"));
}

TEST(InertialFillTest, VisionThatDriftedLessThanTheRefusalIsReplacedToo) {
  // Vision's last 17 frames drift to 2 deg: under the 3 deg at which a gap is refused, over
  // vision's own noise (as paper P01's did with the guided search).
  Fixture f = MakeFixture(20, 8, 12.5);
  const size_t first_lost = 8 * 24;
  DriftIntoTheLoss(first_lost, 17, 2.0, &f);
  std::vector<FrameLocalization> kept = f.frames;
  InertialFillOptions no_replacing;
  no_replacing.max_replace_s = 0;
  absl::StatusOr<InertialFillReport> report = FillLostFramesFromImu(&kept, f.imu, no_replacing);
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_TRUE(report->gaps[0].filled) << "2 deg is under the refusal: " << report->gaps[0].reason;
  const double kept_error_deg = RotationDistanceDeg(kept[first_lost + 54].world_from_camera, f.truth[first_lost + 54]);

  report = FillLostFramesFromImu(&f.frames, f.imu, InertialFillOptions());
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_TRUE(report->gaps[0].filled) << report->gaps[0].reason;
  EXPECT_GE(report->gaps[0].replaced_frames, 8u);
  EXPECT_LE(report->gaps[0].replaced_frames, 17u);
  const double replaced_error_deg = RotationDistanceDeg(f.frames[first_lost + 54].world_from_camera, f.truth[first_lost + 54]);
  EXPECT_LT(replaced_error_deg, 0.5 * kept_error_deg) << "mid-gap, from the drifted frame: " << kept_error_deg << " deg";
}

// Every `interval`-th frame found by a full search (relocalized), the others tracked, except
// that no search succeeded between frames `quiet_from` and `quiet_to` (exclusive).
void MarkSearches(size_t interval, size_t quiet_from, size_t quiet_to, Fixture* f) {
  for (size_t i = 0; i < f->frames.size(); ++i) {
    if (f->frames[i].status == FrameStatus::kLost) continue;
    const bool quiet = i > quiet_from && i < quiet_to;
    f->frames[i].status = (i % interval == 0 && !quiet) ? FrameStatus::kRelocalized : FrameStatus::kTracked;
  }
}

// The tracked frames between the searches at a and b drift away and come back (flow re-anchored
// through a turn): a sine hump, up to peak_deg about y and peak_m along x.
void DriftBetween(size_t a, size_t b, double peak_deg, double peak_m, Fixture* f) {
  for (size_t i = a + 1; i < b; ++i) {
    const double hump = std::sin(M_PI * static_cast<double>(i - a) / static_cast<double>(b - a));
    Rigid3d& pose = f->frames[i].world_from_camera;
    pose.rotation = pose.rotation * Eigen::Quaterniond(Eigen::AngleAxisd(hump * peak_deg / kDegPerRad, Eigen::Vector3d::UnitY()));
    pose.translation += hump * peak_m * Eigen::Vector3d::UnitX();
  }
}

const InertialDriftStretch* StretchFrom(const InertialFillReport& report, size_t first_frame) {
  for (const InertialDriftStretch& stretch : report.drift) {
    if (stretch.first_frame == first_frame) return &stretch;
  }
  return nullptr;
}

TEST(InertialFillTest, DriftBetweenTwoSearchesIsReplacedByTheImusPoses) {
  Fixture f = MakeFixture(20, 100, 100);  // nothing lost
  MarkSearches(10, 200, 240, &f);         // 1.7 s without a search
  DriftBetween(200, 240, 2.0, 0.06, &f);
  double vision_max_deg = 0, vision_max_m = 0;
  for (size_t i = 201; i < 240; ++i) {
    vision_max_deg = std::max(vision_max_deg, RotationDistanceDeg(f.frames[i].world_from_camera, f.truth[i]));
    vision_max_m = std::max(vision_max_m, TranslationDistance(f.frames[i].world_from_camera, f.truth[i]));
  }
  // Only what drifted: vision's own noise (0.1 deg per axis) stays under 1 deg.
  InertialFillOptions options;
  options.drift_replace_above_deg = 1.0;
  absl::StatusOr<InertialFillReport> report = FillLostFramesFromImu(&f.frames, f.imu, options);
  ASSERT_TRUE(report.ok()) << report.status();
  const InertialDriftStretch* stretch = StretchFrom(*report, 201);
  ASSERT_NE(stretch, nullptr);
  EXPECT_TRUE(stretch->replaced) << stretch->reason;
  EXPECT_EQ(stretch->frames, 39u);
  EXPECT_GT(stretch->max_vision_deviation_deg, 1.5);
  EXPECT_EQ(report->drift_replaced_frames, 39) << "the stretches vision holds to its noise are kept";
  double max_deg = 0, max_m = 0;
  for (size_t i = 201; i < 240; ++i) {
    EXPECT_TRUE(f.frames[i].inertial) << i;
    EXPECT_EQ(f.frames[i].status, FrameStatus::kTracked);
    max_deg = std::max(max_deg, RotationDistanceDeg(f.frames[i].world_from_camera, f.truth[i]));
    max_m = std::max(max_m, TranslationDistance(f.frames[i].world_from_camera, f.truth[i]));
  }
  std::cout << "drift between searches: vision " << vision_max_deg << " deg / " << vision_max_m << " m, the IMU "
            << max_deg << " deg / " << max_m << " m\n";
  EXPECT_LT(max_deg, 0.3);
  EXPECT_LT(max_m, 0.01);
  EXPECT_FALSE(f.frames[241].inertial) << "the frames after the search stay vision's";
}

// A fast head turn (115 deg/s, blurred): the full searches fail for 3.3 s while the guided
// search keeps the flow "tracked" on the neighbouring facing of the same product, up to 3.9 deg
// and 13 cm off (the sim's paper P01 at 31-34 s on the eye-height model). The stretch is longer
// than the 3 s drift_max_s was; the gyroscope still holds it.
TEST(InertialFillTest, DriftThroughALongStretchWithoutSearchesIsReplaced) {
  Fixture f = MakeFixture(20, 100, 100);
  MarkSearches(10, 200, 280, &f);  // 3.3 s without a search
  DriftBetween(200, 280, 3.9, 0.13, &f);
  absl::StatusOr<InertialFillReport> report = FillLostFramesFromImu(&f.frames, f.imu, InertialFillOptions());
  ASSERT_TRUE(report.ok()) << report.status();
  const InertialDriftStretch* stretch = StretchFrom(*report, 201);
  ASSERT_NE(stretch, nullptr);
  EXPECT_TRUE(stretch->replaced) << stretch->reason;
  double max_deg = 0, max_m = 0;
  for (size_t i = 201; i < 280; ++i) {
    EXPECT_TRUE(f.frames[i].inertial) << i;
    max_deg = std::max(max_deg, RotationDistanceDeg(f.frames[i].world_from_camera, f.truth[i]));
    max_m = std::max(max_m, TranslationDistance(f.frames[i].world_from_camera, f.truth[i]));
  }
  std::cout << "3.3 s between searches: the IMU " << max_deg << " deg / " << max_m << " m\n";
  EXPECT_LT(max_deg, 0.3);
  EXPECT_LT(max_m, 0.02);
}

TEST(InertialFillTest, DriftBeforeAWrongSearchOrOverTooLongAStretchStaysVisions) {
  // The search closing the stretch is 3 deg off (a look-alike): the gyroscope misses it.
  Fixture f = MakeFixture(20, 100, 100);
  MarkSearches(10, 200, 240, &f);
  DriftBetween(200, 240, 2.0, 0.06, &f);
  f.frames[240].world_from_camera.rotation =
      f.frames[240].world_from_camera.rotation * Eigen::Quaterniond(Eigen::AngleAxisd(3 / kDegPerRad, Eigen::Vector3d::UnitZ()));
  absl::StatusOr<InertialFillReport> report = FillLostFramesFromImu(&f.frames, f.imu, InertialFillOptions());
  ASSERT_TRUE(report.ok()) << report.status();
  const InertialDriftStretch* stretch = StretchFrom(*report, 201);
  ASSERT_NE(stretch, nullptr);
  EXPECT_FALSE(stretch->replaced);
  EXPECT_THAT(stretch->reason, HasSubstr("misses the search at its end"));
  EXPECT_GT(stretch->end_rotation_mismatch_deg, 2.5);
  for (size_t i = 201; i < 240; ++i) EXPECT_FALSE(f.frames[i].inertial) << i;

  // 7.1 s without a search, over drift_max_s (6): left to vision, not even examined.
  Fixture g = MakeFixture(20, 100, 100);
  MarkSearches(10, 200, 370, &g);
  DriftBetween(200, 370, 2.0, 0.06, &g);
  report = FillLostFramesFromImu(&g.frames, g.imu, InertialFillOptions());
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(StretchFrom(*report, 201), nullptr);
  for (size_t i = 201; i < 370; ++i) EXPECT_FALSE(g.frames[i].inertial) << i;

  // Off: nothing changes.
  Fixture h = MakeFixture(20, 100, 100);
  MarkSearches(10, 200, 240, &h);
  DriftBetween(200, 240, 2.0, 0.06, &h);
  InertialFillOptions off;
  off.replace_drift = false;
  const std::vector<FrameLocalization> before = h.frames;
  report = FillLostFramesFromImu(&h.frames, h.imu, off);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_TRUE(report->drift.empty());
  for (size_t i = 0; i < h.frames.size(); ++i) {
    EXPECT_FALSE(h.frames[i].inertial) << i;
    EXPECT_EQ(h.frames[i].world_from_camera.translation, before[i].world_from_camera.translation) << i;
  }
}

TEST(InertialFillTest, FlowCarriedFromTheFirstSearchIntoTheStartIsRefusedWhereTheGyroscopeDisagrees) {
  // The first 2 s lost (a smeared start), then 12 frames the backward fill tracked from the
  // first search (frame 60) into them, drifting away from it up to 6 deg at frame 48.
  Fixture f = MakeFixture(20, 0, 2);
  MarkSearches(10, 47, 60, &f);
  ASSERT_EQ(f.frames[48].status, FrameStatus::kTracked);
  ASSERT_EQ(f.frames[60].status, FrameStatus::kRelocalized);
  for (size_t i = 48; i < 60; ++i) {
    const double drift_deg = 6.0 * static_cast<double>(60 - i) / 12.0;  // 0.5 at 59 ... 6 at 48
    f.frames[i].world_from_camera.rotation =
        f.frames[i].world_from_camera.rotation * Eigen::Quaterniond(Eigen::AngleAxisd(drift_deg / kDegPerRad, Eigen::Vector3d::UnitY()));
  }
  absl::StatusOr<InertialFillReport> report = FillLostFramesFromImu(&f.frames, f.imu, InertialFillOptions());
  ASSERT_TRUE(report.ok()) << report.status();
  // Frames 48-55 drifted 2.5-6 deg: over the 2 deg refusal (vision's noise of up to 0.3 deg
  // aside). 56-59 drifted 0.5-2 deg and are kept, as vision's.
  EXPECT_GE(report->drift_refused_frames, 8);
  EXPECT_LE(report->drift_refused_frames, 9);
  for (size_t i = 48; i < 56; ++i) EXPECT_EQ(f.frames[i].status, FrameStatus::kLost) << i;
  for (size_t i = 57; i < 60; ++i) {
    EXPECT_EQ(f.frames[i].status, FrameStatus::kTracked) << i;
    EXPECT_FALSE(f.frames[i].inertial) << i;
  }
  EXPECT_EQ(f.frames[0].status, FrameStatus::kLost) << "the start stays lost: nothing is made up there";
}

TEST(InertialFillTest, AHeadThatNeverTurnedCannotCalibrate) {
  const Fixture f = MakeFixture(10, 4, 5, /*turning=*/false);
  std::vector<FrameLocalization> frames = f.frames;
  absl::StatusOr<InertialFillReport> report = FillLostFramesFromImu(&frames, f.imu, InertialFillOptions());
  EXPECT_EQ(report.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(report.status().message()), HasSubstr("hardly turned"));
  EXPECT_EQ(frames[4 * 24 + 1].status, FrameStatus::kLost) << "frames untouched";
}

TEST(ImuSamplesFromStreamTest, ConvertsUnitsSkipsNonFiniteRowsAndNamesMissingColumns) {
  ExtraStream stream;
  stream.name = "imu";
  stream.columns = {"gyro_x_deg_s", "gyro_y_deg_s", "gyro_z_deg_s", "accel_x_g", "accel_y_g", "accel_z_g", "quat_w"};
  stream.timestamps_ns = {10, 20, 30};
  stream.values = {180, 0, 0, 0, 0, 1, 1,  //
                   std::nan(""), 0, 0, 0, 0, 1, 1,  //
                   0, 90, 0, 1, 0, 0, 1};
  absl::StatusOr<ImuSamples> samples = ImuSamplesFromStream(stream);
  ASSERT_TRUE(samples.ok()) << samples.status();
  ASSERT_EQ(samples->samples.size(), 2u);
  EXPECT_EQ(samples->skipped_rows, 1);
  EXPECT_NEAR(samples->samples[0].gyro_rad_s.x(), M_PI, 1e-12);
  EXPECT_NEAR(samples->samples[0].accel_m_s2.z(), sim::kStandardGravityMS2, 1e-12);
  EXPECT_NEAR(samples->samples[1].gyro_rad_s.y(), M_PI / 2, 1e-12);
  EXPECT_EQ(samples->samples[1].timestamp_ns, 30);

  stream.columns = {"gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s", "accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2",
                    "quat_w"};
  samples = ImuSamplesFromStream(stream);
  ASSERT_TRUE(samples.ok()) << samples.status();
  EXPECT_NEAR(samples->samples[0].gyro_rad_s.x(), 180, 1e-12);

  stream.columns[4] = "accel_y_ms2";
  EXPECT_THAT(std::string(ImuSamplesFromStream(stream).status().message()),
              HasSubstr("stream 'imu': no accel_{x,y,z}_g or _m_s2 columns"));

  stream.columns[4] = "accel_y_m_s2";
  stream.timestamps_ns = {10, 20, 5};
  EXPECT_THAT(std::string(ImuSamplesFromStream(stream).status().message()), HasSubstr("row 3 timestamp 5 ns"));
}

// The real Neon demo recording's IMU (Bosch BMI085 on the module): the units the importer
// writes are the ones read here. The wearer sits still, so the accelerometer reads 1 g and
// the gyroscope a few deg/s at most.
TEST(ImuSamplesFromStreamTest, ReadsTheRealNeonDemosImu) {
  A3D_REQUIRE_SHARED_DATA(dir, "etg/neon_demo");
  absl::StatusOr<Recording> recording = ImportNeonNative(dir, {});
  ASSERT_TRUE(recording.ok()) << recording.status();
  ASSERT_EQ(recording->streams.size(), 1u);
  absl::StatusOr<ImuSamples> samples = ImuSamplesFromStream(recording->streams[0]);
  ASSERT_TRUE(samples.ok()) << samples.status();
  EXPECT_EQ(samples->samples.size() + samples->skipped_rows, 969u);
  std::vector<double> accel_g, gyro_deg_s;
  for (const ImuSample& sample : samples->samples) {
    accel_g.push_back(sample.accel_m_s2.norm() / sim::kStandardGravityMS2);
    gyro_deg_s.push_back(sample.gyro_rad_s.norm() * kDegPerRad);
  }
  std::nth_element(accel_g.begin(), accel_g.begin() + accel_g.size() / 2, accel_g.end());
  std::nth_element(gyro_deg_s.begin(), gyro_deg_s.begin() + gyro_deg_s.size() / 2, gyro_deg_s.end());
  EXPECT_NEAR(accel_g[accel_g.size() / 2], 1.0, 0.05);
  EXPECT_LT(gyro_deg_s[gyro_deg_s.size() / 2], 20);
}

}  // namespace
}  // namespace a3d::localization

#include "core/sim/eye_model.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include <Eigen/Geometry>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace a3d::sim {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
using ::testing::HasSubstr;

constexpr int64_t kMs = 1'000'000;
constexpr int64_t kS = 1'000'000'000;
constexpr double kPi = 3.14159265358979323846;

Rigid3d StaticHead(int64_t) { return Rigid3d::Identity(); }

// Camera at the world origin turned by yaw_deg (positive toward +x) about the camera y axis.
Rigid3d YawedHead(double yaw_deg) {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(yaw_deg * kPi / 180, Vector3d::UnitY())),
                 Vector3d::Zero());
}

// Head yaw ramping linearly from 0 at ramp_start to final_yaw_deg at ramp_end.
HeadTrajectory YawRamp(int64_t ramp_start_ns, int64_t ramp_end_ns, double final_yaw_deg) {
  return [=](int64_t t_ns) {
    const double s = std::clamp(static_cast<double>(t_ns - ramp_start_ns) /
                                    static_cast<double>(ramp_end_ns - ramp_start_ns),
                                0.0, 1.0);
    return YawedHead(s * final_yaw_deg);
  };
}

// A target seen at (yaw, pitch) from the identity camera at `distance_m`.
GazeTarget TargetAt(double yaw_deg, double pitch_deg, int64_t earliest_ns,
                    double distance_m = 2.0) {
  return {distance_m * DirectionFromYawPitchDeg(Vector2d(yaw_deg, pitch_deg)), earliest_ns, 1};
}

EyeModelOptions QuietOptions() {
  EyeModelOptions options;
  options.blink_rate_hz = 0;
  return options;
}

EyeTrace Simulate(const EyeModelOptions& options, const HeadTrajectory& head, int64_t end_ns,
                  const std::vector<GazeTarget>& targets) {
  absl::StatusOr<EyeTrace> trace = SimulateEyeMovements(options, head, 0, end_ns, targets);
  EXPECT_TRUE(trace.ok()) << trace.status();
  return trace.ok() ? *std::move(trace) : EyeTrace{};
}

double DurationMs(const EyeEventInterval& event) {
  return static_cast<double>(event.end_ns - event.start_ns) / kMs;
}

// Angle between the world ray of a sample's true gaze and the direction to p_world.
double WorldRayErrorDeg(const HeadTrajectory& head, const EyeSample& sample,
                        const Vector3d& p_world) {
  const Rigid3d world_from_camera = head(sample.timestamp_ns);
  return AngleBetweenDeg(world_from_camera.rotation * sample.true_dir_camera,
                         p_world - world_from_camera.translation);
}

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  return values[values.size() / 2];
}

struct MeanStd {
  double mean = 0;
  double std = 0;
};

MeanStd ComputeMeanStd(const std::vector<double>& values) {
  const double mean = std::accumulate(values.begin(), values.end(), 0.0) / values.size();
  double sum_sq = 0;
  for (const double v : values) sum_sq += (v - mean) * (v - mean);
  return {mean, std::sqrt(sum_sq / (values.size() - 1))};
}

TEST(EyeModelOptionsTest, DefaultsAreValid) { EXPECT_TRUE(EyeModelOptions().Validate().ok()); }

TEST(EyeModelOptionsTest, RejectsZeroAndNegativeRatesAndDurations) {
  const auto expect_invalid = [](EyeModelOptions options, const std::string& field) {
    const absl::Status status = options.Validate();
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << field;
    EXPECT_THAT(std::string(status.message()), HasSubstr(field));
  };
  EyeModelOptions options;
  options.gaze_rate_hz = 0;
  expect_invalid(options, "gaze_rate_hz");
  options = {};
  options.gaze_rate_hz = -30;
  expect_invalid(options, "gaze_rate_hz");
  options = {};
  options.blink_rate_hz = -0.1;
  expect_invalid(options, "blink_rate_hz");
  options = {};
  options.blink_duration_ms = 0;
  expect_invalid(options, "blink_duration_ms");
  options = {};
  options.fixation_duration_median_ms = 0;
  expect_invalid(options, "fixation_duration_median_ms");
  options = {};
  options.min_fixation_ms = 300;  // above the median
  expect_invalid(options, "min_fixation_ms");
  options = {};
  options.noise_deg = -0.1;
  expect_invalid(options, "noise_deg");
  options = {};
  options.pursuit_probability = 1.5;
  expect_invalid(options, "pursuit_probability");
  options = {};
  options.pursuit_speed_deg_s = 0;
  expect_invalid(options, "pursuit_speed_deg_s");
  options = {};
  options.gaze_rate_hz = std::nan("");
  expect_invalid(options, "gaze_rate_hz");
}

TEST(EyeModelOptionsTest, ZeroBlinkRateDisablesBlinks) {
  const EyeTrace trace = Simulate(QuietOptions(), StaticHead, 60 * kS, {TargetAt(0, 0, 0)});
  EXPECT_TRUE(std::none_of(trace.samples.begin(), trace.samples.end(),
                           [](const EyeSample& s) { return s.blink; }));
}

TEST(SimulateEyeMovementsTest, RejectsBadInputs) {
  const EyeModelOptions options;
  EXPECT_EQ(SimulateEyeMovements(options, HeadTrajectory(), 0, kS, {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(SimulateEyeMovements(options, StaticHead, kS, kS, {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  GazeTarget bad = TargetAt(0, 0, 0);
  bad.p_world.x() = std::nan("");
  const absl::Status status = SimulateEyeMovements(options, StaticHead, 0, kS, {bad}).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(status.message()), HasSubstr("target 0"));
}

TEST(SimulateEyeMovementsTest, SampleTimestampsAreExactlyAtTheRate) {
  for (const double rate_hz : {30.0, 200.0}) {
    EyeModelOptions options;
    options.gaze_rate_hz = rate_hz;
    const int64_t start_ns = 1'000'000'007;
    const absl::StatusOr<EyeTrace> trace =
        SimulateEyeMovements(options, StaticHead, start_ns, start_ns + 10 * kS, {});
    ASSERT_TRUE(trace.ok()) << trace.status();
    ASSERT_EQ(trace->samples.size(), static_cast<size_t>(10 * rate_hz) + 1) << rate_hz;
    for (size_t k = 0; k < trace->samples.size(); ++k) {
      ASSERT_EQ(trace->samples[k].timestamp_ns,
                start_ns + std::llround(static_cast<double>(k) * 1e9 / rate_hz))
          << "rate " << rate_hz << " sample " << k;
    }
  }
}

TEST(SimulateEyeMovementsTest, EventsTileTheSpanAndBlinksLieInside) {
  const int64_t end_ns = 60 * kS;
  const EyeTrace trace =
      Simulate(EyeModelOptions(), StaticHead, end_ns, {TargetAt(0, 0, 0), TargetAt(10, 5, 5 * kS)});
  int64_t covered_until_ns = 0;
  for (size_t i = 0; i < trace.events.size(); ++i) {
    const EyeEventInterval& event = trace.events[i];
    if (i > 0) {
      EXPECT_LE(trace.events[i - 1].start_ns, event.start_ns);
    }
    EXPECT_LT(event.start_ns, event.end_ns);
    EXPECT_LE(event.end_ns, end_ns);
    if (event.type == EyeEvent::kBlink) continue;
    EXPECT_EQ(event.start_ns, covered_until_ns) << "event " << i;
    covered_until_ns = event.end_ns;
  }
  EXPECT_EQ(covered_until_ns, end_ns);
}

TEST(SimulateEyeMovementsTest, FixationDurationMedianAndSpreadMatchTheOptions) {
  EyeModelOptions options = QuietOptions();
  options.fixation_duration_median_ms = 300;
  const EyeTrace trace = Simulate(options, StaticHead, 600 * kS, {TargetAt(0, 0, 0)});
  std::vector<double> durations_ms;
  std::vector<double> log_durations;
  for (size_t i = 0; i + 1 < trace.events.size(); ++i) {  // the last one is cut at the end
    if (trace.events[i].type != EyeEvent::kFixation) continue;
    durations_ms.push_back(DurationMs(trace.events[i]));
    log_durations.push_back(std::log(durations_ms.back()));
  }
  ASSERT_GT(durations_ms.size(), 1000u);
  EXPECT_NEAR(Median(durations_ms), 300, 0.15 * 300);
  EXPECT_NEAR(ComputeMeanStd(log_durations).std, 0.45, 0.15 * 0.45);
  EXPECT_GE(*std::min_element(durations_ms.begin(), durations_ms.end()), 80);
}

// Targets whose successive angular distances are 5, 10, ..., 30 degrees.
std::vector<GazeTarget> MainSequenceTargets() {
  std::vector<GazeTarget> targets;
  const double yaws_deg[] = {0, 5, -5, 10, -10, 15, -15};
  for (int i = 0; i < 7; ++i) targets.push_back(TargetAt(yaws_deg[i], 0, i * 2 * kS));
  return targets;
}

TEST(SimulateEyeMovementsTest, SaccadeDurationsFollowTheMainSequence) {
  EyeModelOptions options = QuietOptions();
  options.gaze_rate_hz = 1000;
  const std::vector<GazeTarget> targets = MainSequenceTargets();
  const EyeTrace trace = Simulate(options, StaticHead, 15 * kS, targets);
  int checked = 0;
  for (size_t i = 1; i + 1 < trace.events.size(); ++i) {
    const EyeEventInterval& before = trace.events[i - 1];
    const EyeEventInterval& saccade = trace.events[i];
    const EyeEventInterval& after = trace.events[i + 1];
    if (saccade.type != EyeEvent::kSaccade || before.target_index < 0 ||
        after.target_index != before.target_index + 1) {
      continue;
    }
    const double amplitude_deg = AngleBetweenDeg(targets[before.target_index].p_world,
                                                 targets[after.target_index].p_world);
    // Landing offsets (<= 1 deg at each end) move the amplitude by <= 2 deg, i.e. 4.4 ms.
    EXPECT_NEAR(DurationMs(saccade), 2.2 * amplitude_deg + 21, 5) << amplitude_deg;
    EXPECT_NEAR(saccade.amplitude_deg, amplitude_deg, 2.0);
    ++checked;
  }
  EXPECT_EQ(checked, 6);
}

TEST(SimulateEyeMovementsTest, SaccadePeakVelocityIsPlausible) {
  EyeModelOptions options = QuietOptions();
  options.gaze_rate_hz = 1000;
  options.max_refixation_offset_deg = 0;
  const EyeTrace trace = Simulate(options, StaticHead, 15 * kS, MainSequenceTargets());
  int checked = 0;
  for (const EyeEventInterval& event : trace.events) {
    if (event.type != EyeEvent::kSaccade || event.amplitude_deg < 4.5) continue;
    double peak_deg_s = 0;
    for (size_t k = 1; k < trace.samples.size(); ++k) {
      const EyeSample& sample = trace.samples[k];
      if (sample.timestamp_ns <= event.start_ns || sample.timestamp_ns > event.end_ns) continue;
      peak_deg_s = std::max(
          peak_deg_s, AngleBetweenDeg(sample.true_dir_camera, trace.samples[k - 1].true_dir_camera) /
                          1e-3);
    }
    const double duration_s = DurationMs(event) / 1e3;
    // Never faster than the minimum-jerk peak; within [1, 2] x the exponential main sequence.
    EXPECT_LE(peak_deg_s, kMinimumJerkPeakFactor * event.amplitude_deg / duration_s * 1.001);
    EXPECT_GE(peak_deg_s, SaccadePeakVelocityReferenceDegS(event.amplitude_deg));
    EXPECT_LE(peak_deg_s, 2 * SaccadePeakVelocityReferenceDegS(event.amplitude_deg));
    ++checked;
  }
  EXPECT_EQ(checked, 6);
}

// Head turning +-20 deg in yaw, +-5 deg in pitch and swaying 10 cm, target 2 m ahead.
Rigid3d MovingHead(int64_t t_ns) {
  const double t_s = static_cast<double>(t_ns) / kS;
  const Eigen::Quaterniond rotation =
      Eigen::AngleAxisd(20 * kPi / 180 * std::sin(2 * kPi * 0.5 * t_s), Vector3d::UnitY()) *
      Eigen::AngleAxisd(5 * kPi / 180 * std::sin(2 * kPi * 0.3 * t_s), Vector3d::UnitX());
  return Rigid3d(rotation, Vector3d(0.1 * std::sin(2 * kPi * 0.2 * t_s), 0, 0));
}

TEST(SimulateEyeMovementsTest, FixationKeepsTheWorldTargetOnTheGazeRayWhileTheHeadMoves) {
  EyeModelOptions options = QuietOptions();
  options.gaze_rate_hz = 200;
  options.max_refixation_offset_deg = 0;
  const GazeTarget target = TargetAt(0, 0, 0);
  const EyeTrace trace = Simulate(options, MovingHead, 20 * kS, {target});
  int fixation_samples = 0;
  Eigen::AlignedBox2d yaw_pitch_range;
  for (const EyeSample& sample : trace.samples) {
    if (sample.target_index != 0) continue;
    ASSERT_EQ(sample.event, EyeEvent::kFixation);
    EXPECT_LT(WorldRayErrorDeg(MovingHead, sample, target.p_world), 0.01);
    yaw_pitch_range.extend(YawPitchDeg(sample.true_dir_camera));
    ++fixation_samples;
  }
  EXPECT_GT(fixation_samples, 0.8 * trace.samples.size());
  // The eye really counter-rotated in the head.
  EXPECT_GT(yaw_pitch_range.sizes().x(), 30);
  EXPECT_GT(yaw_pitch_range.sizes().y(), 7);
}

TEST(SimulateEyeMovementsTest, RefixationsLandWithinOneDegreeAndHoldTheirWorldPoint) {
  EyeModelOptions options = QuietOptions();
  options.gaze_rate_hz = 200;
  const GazeTarget target = TargetAt(0, 0, 0);
  const EyeTrace trace = Simulate(options, MovingHead, 20 * kS, {target});
  double max_offset_deg = 0;
  for (const EyeEventInterval& event : trace.events) {
    if (event.type != EyeEvent::kFixation || event.target_index != 0) continue;
    const EyeSample* first = nullptr;
    Vector3d p_fixated_world;
    for (const EyeSample& sample : trace.samples) {
      if (sample.timestamp_ns < event.start_ns || sample.timestamp_ns >= event.end_ns) continue;
      if (first == nullptr) {
        // The fixated point: on the first sample's ray, at the target's distance.
        first = &sample;
        const Rigid3d world_from_camera = MovingHead(sample.timestamp_ns);
        const double distance_m = (target.p_world - world_from_camera.translation).norm();
        p_fixated_world = world_from_camera * (distance_m * sample.true_dir_camera);
      }
      EXPECT_LT(WorldRayErrorDeg(MovingHead, sample, p_fixated_world), 0.01);
      max_offset_deg = std::max(max_offset_deg, WorldRayErrorDeg(MovingHead, sample, target.p_world));
    }
  }
  // Offsets are drawn at landing; head translation changes them by parallax (< 0.01 deg here).
  EXPECT_LE(max_offset_deg, 1.0 + 0.01);
  EXPECT_GT(max_offset_deg, 0.3);  // the offsets exist
}

TEST(SimulateEyeMovementsTest, MeasuredMinusTrueHasTheCalibrationBiasAndNoise) {
  EyeModelOptions options;
  const EyeTrace trace =
      Simulate(options, MovingHead, 600 * kS, {TargetAt(0, 0, 0), TargetAt(10, -5, 60 * kS)});
  std::vector<double> yaw_errors_deg;
  std::vector<double> pitch_errors_deg;
  for (const EyeSample& sample : trace.samples) {
    if (sample.blink) continue;
    const Vector2d error_deg =
        YawPitchDeg(sample.measured_dir_camera) - YawPitchDeg(sample.true_dir_camera);
    yaw_errors_deg.push_back(error_deg.x());
    pitch_errors_deg.push_back(error_deg.y());
  }
  const MeanStd yaw = ComputeMeanStd(yaw_errors_deg);
  const MeanStd pitch = ComputeMeanStd(pitch_errors_deg);
  EXPECT_NEAR(yaw.mean, options.calibration_bias_deg.x(), 0.05);
  EXPECT_NEAR(pitch.mean, options.calibration_bias_deg.y(), 0.05);
  EXPECT_NEAR(yaw.std, options.noise_deg, 0.15 * options.noise_deg);
  EXPECT_NEAR(pitch.std, options.noise_deg, 0.15 * options.noise_deg);
  for (const EyeSample& sample : trace.samples) {
    ASSERT_NEAR(sample.true_dir_camera.norm(), 1.0, 1e-12);
    ASSERT_NEAR(sample.measured_dir_camera.norm(), 1.0, 1e-12);
  }
}

TEST(SimulateEyeMovementsTest, BlinksComeAtTheConfiguredRate) {
  EyeModelOptions options;
  const int64_t end_ns = 1200 * kS;
  const EyeTrace trace = Simulate(options, StaticHead, end_ns, {TargetAt(0, 0, 0)});
  int blinks = 0;
  for (const EyeEventInterval& event : trace.events) {
    if (event.type != EyeEvent::kBlink) continue;
    ++blinks;
    if (event.end_ns < end_ns) {
      EXPECT_NEAR(DurationMs(event), options.blink_duration_ms, 1e-6);
    }
  }
  const double expected = options.blink_rate_hz * 1200;
  EXPECT_NEAR(blinks, expected, 0.2 * expected);  // ~3 standard deviations
  const auto blink_samples = std::count_if(trace.samples.begin(), trace.samples.end(),
                                           [](const EyeSample& s) { return s.blink; });
  const double expected_fraction = options.blink_rate_hz * options.blink_duration_ms / 1e3;
  EXPECT_NEAR(static_cast<double>(blink_samples) / trace.samples.size(), expected_fraction,
              0.25 * expected_fraction);
  for (const EyeSample& sample : trace.samples) {
    ASSERT_EQ(sample.blink, sample.event == EyeEvent::kBlink);
  }
}

bool SameTrace(const EyeTrace& a, const EyeTrace& b) {
  if (a.samples.size() != b.samples.size() || a.events.size() != b.events.size()) return false;
  for (size_t i = 0; i < a.samples.size(); ++i) {
    if (a.samples[i].measured_dir_camera != b.samples[i].measured_dir_camera ||
        a.samples[i].true_dir_camera != b.samples[i].true_dir_camera) {
      return false;
    }
  }
  for (size_t i = 0; i < a.events.size(); ++i) {
    if (a.events[i].start_ns != b.events[i].start_ns || a.events[i].type != b.events[i].type) {
      return false;
    }
  }
  return true;
}

TEST(SimulateEyeMovementsTest, DeterministicForASeed) {
  EyeModelOptions options;
  const std::vector<GazeTarget> targets = MainSequenceTargets();
  const EyeTrace a = Simulate(options, MovingHead, 15 * kS, targets);
  const EyeTrace b = Simulate(options, MovingHead, 15 * kS, targets);
  EXPECT_TRUE(SameTrace(a, b));
  options.seed = 2;
  EXPECT_FALSE(SameTrace(a, Simulate(options, MovingHead, 15 * kS, targets)));
}

bool AllWithinOrbit(const EyeTrace& trace, double max_deg) {
  return std::all_of(trace.samples.begin(), trace.samples.end(), [&](const EyeSample& s) {
    return AngleBetweenDeg(s.true_dir_camera, Vector3d::UnitZ()) <= max_deg;
  });
}

int64_t FirstSampleOnTarget(const EyeTrace& trace, int target_index) {
  for (const EyeSample& sample : trace.samples) {
    if (sample.target_index == target_index) return sample.timestamp_ns;
  }
  return -1;
}

TEST(SimulateEyeMovementsTest, TargetOutsideTheOrbitIsWaitedForUntilTheHeadTurns) {
  // Target 60 deg to the right; the head turns there between 2 s and 4 s.
  const HeadTrajectory head = YawRamp(2 * kS, 4 * kS, 60);
  const EyeTrace trace = Simulate(QuietOptions(), head, 8 * kS, {TargetAt(60, 0, 0)});
  const int64_t first_ns = FirstSampleOnTarget(trace, 0);
  // Reachable once the head has turned 25 deg (2.83 s), reached within a few fixations.
  EXPECT_GE(first_ns, 2 * kS + 25 * 2 * kS / 60);
  EXPECT_LE(first_ns, 5 * kS);
  EXPECT_TRUE(AllWithinOrbit(trace, 35.1));
}

TEST(SimulateEyeMovementsTest, UnreachableTargetIsSkippedWhenTheNextIsDue) {
  const EyeTrace trace =
      Simulate(QuietOptions(), StaticHead, 5 * kS, {TargetAt(60, 0, 0), TargetAt(10, 0, kS)});
  EXPECT_EQ(FirstSampleOnTarget(trace, 0), -1);
  EXPECT_GE(FirstSampleOnTarget(trace, 1), kS);
  EXPECT_LE(FirstSampleOnTarget(trace, 1), 2 * kS);
  // Before target 1 was due the eye looked around, on model-chosen points.
  EXPECT_EQ(trace.samples.front().target_index, -1);
  EXPECT_EQ(trace.samples.front().event, EyeEvent::kFixation);
}

TEST(SimulateEyeMovementsTest, FixationEndsWhenTheHeadTurnsTheTargetOutOfRange) {
  // Target straight ahead; the head turns 90 deg away between 1 s and 3 s.
  const HeadTrajectory head = YawRamp(1 * kS, 3 * kS, 90);
  EyeModelOptions options = QuietOptions();
  options.gaze_rate_hz = 200;
  const EyeTrace trace = Simulate(options, head, 5 * kS, {TargetAt(0, 0, 0)});
  for (const EyeSample& sample : trace.samples) {
    // The target is 35 deg off the axis at 1 s + 35/45 s.
    if (sample.timestamp_ns > 1 * kS + 36 * kS / 45) {
      ASSERT_NE(sample.target_index, 0);
    }
  }
  EXPECT_EQ(FirstSampleOnTarget(trace, 0), 0);
  EXPECT_TRUE(AllWithinOrbit(trace, 35.1));
}

TEST(SimulateEyeMovementsTest, PursuitMovesToNewTargetsSlowly) {
  EyeModelOptions options = QuietOptions();
  options.pursuit_probability = 1;
  options.gaze_rate_hz = 200;
  options.max_refixation_offset_deg = 0;
  const EyeTrace trace =
      Simulate(options, StaticHead, 8 * kS, {TargetAt(-10, 0, 0), TargetAt(10, 0, 3 * kS)});
  int pursuits = 0;
  for (const EyeEventInterval& event : trace.events) {
    if (event.type != EyeEvent::kPursuit) continue;
    ++pursuits;
    EXPECT_NEAR(event.amplitude_deg, 20, 1e-6);
    EXPECT_NEAR(DurationMs(event), 20.0 / options.pursuit_speed_deg_s * 1e3, 1e-3);
  }
  EXPECT_EQ(pursuits, 1);
  for (size_t k = 1; k < trace.samples.size(); ++k) {
    if (trace.samples[k].event != EyeEvent::kPursuit) continue;
    const double speed_deg_s = AngleBetweenDeg(trace.samples[k].true_dir_camera,
                                               trace.samples[k - 1].true_dir_camera) *
                               options.gaze_rate_hz;
    EXPECT_LE(speed_deg_s, 30);  // smooth pursuit stays below ~30 deg/s
    EXPECT_EQ(trace.samples[k].target_index, -1);
  }
}

TEST(AnglesTest, YawPitchConventionAndRoundTrip) {
  const Vector3d right = ApplyAngularOffsetDeg(Vector3d::UnitZ(), Vector2d(10, 0));
  EXPECT_GT(right.x(), 0);
  EXPECT_NEAR(AngleBetweenDeg(right, Vector3d::UnitZ()), 10, 1e-9);
  const Vector3d up = ApplyAngularOffsetDeg(Vector3d::UnitZ(), Vector2d(0, 10));
  EXPECT_LT(up.y(), 0);
  EXPECT_NEAR(AngleBetweenDeg(up, Vector3d::UnitZ()), 10, 1e-9);
  for (const Vector2d& yaw_pitch_deg : {Vector2d(-30, 20), Vector2d(5, -33), Vector2d(0.1, 0)}) {
    const Vector3d dir = DirectionFromYawPitchDeg(yaw_pitch_deg);
    EXPECT_NEAR(dir.norm(), 1, 1e-12);
    EXPECT_TRUE(YawPitchDeg(3 * dir).isApprox(yaw_pitch_deg, 1e-12));
    const Vector2d offset_deg(0.4, -0.3);
    EXPECT_TRUE(
        YawPitchDeg(ApplyAngularOffsetDeg(dir, offset_deg)).isApprox(yaw_pitch_deg + offset_deg, 1e-12));
  }
}

TEST(KinematicsTest, MainSequenceAndMinimumJerkProfile) {
  EXPECT_DOUBLE_EQ(SaccadeDurationMs(10), 43);
  EXPECT_NEAR(SaccadePeakVelocityReferenceDegS(14), 500 * (1 - std::exp(-1.0)), 1e-9);
  EXPECT_DOUBLE_EQ(MinimumJerk(0), 0);
  EXPECT_DOUBLE_EQ(MinimumJerk(1), 1);
  EXPECT_DOUBLE_EQ(MinimumJerk(0.5), 0.5);
  const double h = 1e-6;
  EXPECT_NEAR((MinimumJerk(0.5 + h) - MinimumJerk(0.5 - h)) / (2 * h), kMinimumJerkPeakFactor,
              1e-6);
  EXPECT_NEAR((MinimumJerk(h) - MinimumJerk(0)) / h, 0, 1e-6);
}

}  // namespace
}  // namespace a3d::sim

#include "core/sim/eye_model.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <random>

#include <Eigen/Geometry>

#include "absl/strings/str_cat.h"
#include "core/sim/model_util.h"
#include "core/util/status.h"

namespace a3d::sim {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

constexpr double kDegPerRad = 180.0 / M_PI;
constexpr double kNsPerMs = 1e6;
constexpr double kNsPerS = 1e9;
// Model-chosen look-around points lie within this many degrees of the camera axis,
// horizontally and vertically: in free viewing the eye rarely goes further into the orbit,
// larger gaze shifts recruit the head (Stahl 1999, Exp Brain Res 126:41).
constexpr double kLookAroundYawDeg = 15;
constexpr double kLookAroundPitchDeg = 10;
// Step and resolution of the search for the moment a fixated point leaves the orbit range.
constexpr int64_t kOrbitCheckStepNs = 10'000'000;
constexpr int64_t kOrbitExitResolutionNs = 500'000;
// Pursuit movements take at least this long (a pursuit of a tiny amplitude is a glide).
constexpr double kMinPursuitMs = 100;
// Independent random streams, so that e.g. enabling blinks does not change the gaze plan.
enum class Stream : uint32_t { kPlan = 1, kBlinks = 2, kNoise = 3 };

std::mt19937 MakeRng(uint32_t seed, Stream stream) {
  return MakeRandomStream(seed, static_cast<uint32_t>(stream));
}

// Direction from the camera centre to a world point, in the camera frame.
Vector3d DirCamera(const Rigid3d& world_from_camera, const Vector3d& p_world) {
  return (world_from_camera.rotation.conjugate() * (p_world - world_from_camera.translation))
      .normalized();
}

// Spherical interpolation between unit directions a (s = 0) and b (s = 1).
Vector3d SlerpDir(const Vector3d& a, const Vector3d& b, double s) {
  const Eigen::Quaterniond a_to_b = Eigen::Quaterniond::FromTwoVectors(a, b);
  return (Eigen::Quaterniond::Identity().slerp(s, a_to_b) * a).normalized();
}

// A planned movement or fixation. Fixations have from_world == to_world.
struct Segment {
  EyeEvent type = EyeEvent::kFixation;
  int64_t start_ns = 0;
  int64_t end_ns = 0;  // may pass the simulated end; the event list clips it
  int target_index = -1;
  Vector3d from_world = Vector3d::Zero();
  Vector3d to_world = Vector3d::Zero();
  double amplitude_deg = 0;
  Vector3d from_dir_camera = Vector3d::UnitZ();  // saccades: eye-in-head direction at onset
};

struct Interval {
  int64_t start_ns = 0;
  int64_t end_ns = 0;
};

// The true gaze direction at `timestamp_ns` within `segment`, in the camera frame.
Vector3d SegmentDirCamera(const Segment& segment, const Rigid3d& world_from_camera,
                          int64_t timestamp_ns) {
  if (segment.type == EyeEvent::kFixation) return DirCamera(world_from_camera, segment.to_world);
  const double tau = std::clamp(static_cast<double>(timestamp_ns - segment.start_ns) /
                                    static_cast<double>(segment.end_ns - segment.start_ns),
                                0.0, 1.0);
  const double s = MinimumJerk(tau);
  if (segment.type == EyeEvent::kPursuit) {
    // Pursuit follows a world point gliding from the old to the new fixation point.
    return DirCamera(world_from_camera,
                     segment.from_world + s * (segment.to_world - segment.from_world));
  }
  // A saccade rotates the eye in the orbit from its position at onset to where the new point
  // is seen from the current head pose. The old point is not tracked during the saccade:
  // the VOR is largely switched off during gaze saccades (Laurutis & Robinson 1986,
  // J Physiol 373:209), and so the eye cannot be carried out of the orbit range.
  return SlerpDir(segment.from_dir_camera, DirCamera(world_from_camera, segment.to_world), s);
}

// Decides the sequence of fixations and movements. See the header for the rules.
class GazePlanner {
 public:
  GazePlanner(const EyeModelOptions& options, const HeadTrajectory& world_from_camera,
              const std::vector<GazeTarget>& targets, int64_t start_ns, int64_t end_ns)
      : options_(options),
        world_from_camera_(world_from_camera),
        targets_(targets),
        start_ns_(start_ns),
        end_ns_(end_ns),
        rng_(MakeRng(options.seed, Stream::kPlan)) {}

  std::vector<Segment> Plan();

 private:
  struct Fixation {
    Vector3d p_world;
    int target_index = -1;
  };

  bool InOrbit(const Vector3d& p_world, int64_t timestamp_ns) const;
  int64_t DrawFixationNs();
  int64_t OrbitExitNs(const Vector3d& p_world, int64_t from_ns, int64_t to_ns) const;
  std::optional<int> TakeDueTarget(int64_t timestamp_ns);
  Fixation ChooseNext(const Fixation* current, bool current_lost, int64_t timestamp_ns);
  Fixation OnTarget(int target_index, int64_t timestamp_ns);
  Fixation LookAround(int64_t timestamp_ns);
  Segment Movement(const Fixation& from, const Fixation& to, int64_t timestamp_ns);

  const EyeModelOptions& options_;
  const HeadTrajectory& world_from_camera_;
  const std::vector<GazeTarget>& targets_;
  const int64_t start_ns_;
  const int64_t end_ns_;
  size_t next_target_ = 0;
  std::mt19937 rng_;
};

std::vector<Segment> GazePlanner::Plan() {
  std::vector<Segment> segments;
  int64_t t_ns = start_ns_;
  Fixation current = ChooseNext(nullptr, false, t_ns);
  while (true) {
    const int64_t planned_end_ns = std::min(t_ns + DrawFixationNs(), end_ns_);
    const int64_t end_ns = OrbitExitNs(current.p_world, t_ns, planned_end_ns);
    // A point already out of range when the eye lands is left at once (no fixation).
    if (end_ns > t_ns) {
      segments.push_back({EyeEvent::kFixation, t_ns, end_ns, current.target_index,
                          current.p_world, current.p_world, 0.0, Vector3d::UnitZ()});
    }
    t_ns = end_ns;
    if (t_ns >= end_ns_) break;
    const Fixation next = ChooseNext(&current, end_ns < planned_end_ns, t_ns);
    segments.push_back(Movement(current, next, t_ns));
    t_ns = segments.back().end_ns;
    if (t_ns >= end_ns_) break;
    current = next;
  }
  return segments;
}

bool GazePlanner::InOrbit(const Vector3d& p_world, int64_t timestamp_ns) const {
  const Vector3d dir = DirCamera(world_from_camera_(timestamp_ns), p_world);
  return AngleBetweenDeg(dir, Vector3d::UnitZ()) <= options_.max_orbit_deg;
}

// Log-normal fixation duration; draws below min_fixation_ms are redrawn (a truncated
// log-normal). Fixation durations in scene viewing are right-skewed with means of
// 260-330 ms (Rayner 2009, QJEP 62:1457); the default median of 250 ms and sigma 0.45 give
// a mean of 277 ms.
int64_t GazePlanner::DrawFixationNs() {
  // A scaled unit normal rather than std::lognormal_distribution, which needs sigma > 0.
  std::normal_distribution<double> unit_normal(0.0, 1.0);
  double ms = options_.min_fixation_ms;
  for (int attempt = 0; attempt < 100; ++attempt) {
    const double draw_ms = options_.fixation_duration_median_ms *
                           std::exp(options_.fixation_duration_sigma * unit_normal(rng_));
    if (draw_ms >= options_.min_fixation_ms) {
      ms = draw_ms;
      break;
    }
  }
  return static_cast<int64_t>(std::llround(ms * kNsPerMs));
}

// Last time in [from_ns, to_ns) at which p_world is still in the orbit range before it
// leaves it (to within kOrbitExitResolutionNs), or to_ns when it stays in range.
int64_t GazePlanner::OrbitExitNs(const Vector3d& p_world, int64_t from_ns,
                                 int64_t to_ns) const {
  int64_t inside_ns = from_ns;
  for (int64_t t_ns = from_ns; t_ns < to_ns;) {
    t_ns = std::min(t_ns + kOrbitCheckStepNs, to_ns);
    if (!InOrbit(p_world, t_ns)) {
      int64_t outside_ns = t_ns;
      while (outside_ns - inside_ns > kOrbitExitResolutionNs) {
        const int64_t mid_ns = inside_ns + (outside_ns - inside_ns) / 2;
        (InOrbit(p_world, mid_ns) ? inside_ns : outside_ns) = mid_ns;
      }
      return inside_ns;
    }
    inside_ns = t_ns;
  }
  return to_ns;
}

// The next scheduled target if it is due and reachable (and consumes it). A due target
// outside the orbit range is waited for until a later target is due as well; then skipped.
std::optional<int> GazePlanner::TakeDueTarget(int64_t timestamp_ns) {
  while (next_target_ < targets_.size()) {
    const GazeTarget& target = targets_[next_target_];
    if (target.earliest_ns > timestamp_ns) return std::nullopt;
    if (InOrbit(target.p_world, timestamp_ns)) return static_cast<int>(next_target_++);
    const bool later_due = next_target_ + 1 < targets_.size() &&
                           targets_[next_target_ + 1].earliest_ns <= timestamp_ns;
    if (!later_due) return std::nullopt;
    ++next_target_;
  }
  return std::nullopt;
}

// Where to look after the current fixation (nullptr at the start): the next due target,
// else the current target again, else a look-around point.
GazePlanner::Fixation GazePlanner::ChooseNext(const Fixation* current, bool current_lost,
                                              int64_t timestamp_ns) {
  if (const std::optional<int> due = TakeDueTarget(timestamp_ns)) {
    return OnTarget(*due, timestamp_ns);
  }
  if (current != nullptr && current->target_index >= 0 && !current_lost) {
    return OnTarget(current->target_index, timestamp_ns);
  }
  return LookAround(timestamp_ns);
}

// A fixation point near a target: the target seen with a random landing offset of at most
// max_refixation_offset_deg (Gaussian with half that as std per axis, clipped), at the
// target's distance.
GazePlanner::Fixation GazePlanner::OnTarget(int target_index, int64_t timestamp_ns) {
  const Vector3d& p_target = targets_[target_index].p_world;
  const double max_offset_deg = options_.max_refixation_offset_deg;
  if (max_offset_deg <= 0) return {p_target, target_index};
  std::normal_distribution<double> offset_deg(0.0, max_offset_deg / 2);
  Vector2d offset;
  offset.x() = offset_deg(rng_);
  offset.y() = offset_deg(rng_);
  if (offset.norm() > max_offset_deg) offset *= max_offset_deg / offset.norm();
  const Rigid3d world_from_camera = world_from_camera_(timestamp_ns);
  const Vector3d dir = DirCamera(world_from_camera, p_target);
  const double distance = (p_target - world_from_camera.translation).norm();
  return {world_from_camera * (distance * ApplyAngularOffsetDeg(dir, offset)), target_index};
}

// A point the model chooses itself when no target is due or reachable.
GazePlanner::Fixation GazePlanner::LookAround(int64_t timestamp_ns) {
  // Kept well inside a small orbit range too.
  const double max_yaw_deg = std::min(kLookAroundYawDeg, options_.max_orbit_deg / 2);
  const double max_pitch_deg = std::min(kLookAroundPitchDeg, options_.max_orbit_deg / 2);
  std::uniform_real_distribution<double> yaw_deg(-max_yaw_deg, max_yaw_deg);
  std::uniform_real_distribution<double> pitch_deg(-max_pitch_deg, max_pitch_deg);
  const double yaw = yaw_deg(rng_);
  const double pitch = pitch_deg(rng_);
  const Vector3d dir = DirectionFromYawPitchDeg(Vector2d(yaw, pitch));
  return {world_from_camera_(timestamp_ns) * (options_.look_around_distance_m * dir), -1};
}

// The saccade (or, to a new target with pursuit_probability, the pursuit) from one
// fixation point to the next, starting at timestamp_ns.
Segment GazePlanner::Movement(const Fixation& from, const Fixation& to, int64_t timestamp_ns) {
  const Rigid3d world_from_camera = world_from_camera_(timestamp_ns);
  const Vector3d from_dir_camera = DirCamera(world_from_camera, from.p_world);
  const double amplitude_deg =
      AngleBetweenDeg(from_dir_camera, DirCamera(world_from_camera, to.p_world));
  const bool new_target = to.target_index >= 0 && to.target_index != from.target_index;
  const bool pursuit =
      std::bernoulli_distribution(options_.pursuit_probability)(rng_) && new_target;
  const double duration_ms =
      pursuit ? std::max(kMinPursuitMs, 1e3 * amplitude_deg / options_.pursuit_speed_deg_s)
              : SaccadeDurationMs(amplitude_deg);
  const int64_t end_ns = timestamp_ns + std::llround(duration_ms * kNsPerMs);
  return {pursuit ? EyeEvent::kPursuit : EyeEvent::kSaccade, timestamp_ns, end_ns, -1,
          from.p_world, to.p_world, amplitude_deg, from_dir_camera};
}

// Blink intervals: a renewal process whose onsets are on average 1 / blink_rate_hz apart
// (spontaneous blink rate ~15-20 per minute, Bentivoglio et al. 1997, Mov Disord 12:1028;
// blink duration 100-400 ms, Caffier et al. 2003, Eur J Appl Physiol 89:319).
std::vector<Interval> PlanBlinks(const EyeModelOptions& options, int64_t start_ns,
                                 int64_t end_ns) {
  std::vector<Interval> blinks;
  if (options.blink_rate_hz <= 0) return blinks;
  const double duration_s = options.blink_duration_ms / 1e3;
  std::exponential_distribution<double> gap_s(1.0 / (1.0 / options.blink_rate_hz - duration_s));
  std::mt19937 rng = MakeRng(options.seed, Stream::kBlinks);
  const int64_t duration_ns = std::llround(duration_s * kNsPerS);
  for (int64_t t_ns = start_ns + std::llround(gap_s(rng) * kNsPerS); t_ns <= end_ns;
       t_ns += duration_ns + std::llround(gap_s(rng) * kNsPerS)) {
    blinks.push_back({t_ns, t_ns + duration_ns});
  }
  return blinks;
}

// Samples the planned segments at the configured rate, adding blinks, noise and bias.
std::vector<EyeSample> SampleTrace(const EyeModelOptions& options,
                                   const HeadTrajectory& world_from_camera,
                                   const std::vector<Segment>& segments,
                                   const std::vector<Interval>& blinks, int64_t start_ns,
                                   int64_t end_ns) {
  std::mt19937 rng = MakeRng(options.seed, Stream::kNoise);
  std::normal_distribution<double> unit_normal(0.0, 1.0);  // scaled: noise_deg may be 0
  std::vector<EyeSample> samples;
  size_t segment_index = 0;
  size_t blink_index = 0;
  for (int64_t k = 0;; ++k) {
    const int64_t t_ns = SampleTimestampNs(start_ns, k, options.gaze_rate_hz);
    if (t_ns > end_ns) break;
    while (segment_index + 1 < segments.size() && segments[segment_index].end_ns <= t_ns) {
      ++segment_index;
    }
    while (blink_index < blinks.size() && blinks[blink_index].end_ns <= t_ns) ++blink_index;
    const Segment& segment = segments[segment_index];
    EyeSample sample;
    sample.timestamp_ns = t_ns;
    sample.true_dir_camera = SegmentDirCamera(segment, world_from_camera(t_ns), t_ns);
    const double yaw_noise = unit_normal(rng);  // separate statements fix the draw order
    const double pitch_noise = unit_normal(rng);
    const Vector2d error_deg =
        options.calibration_bias_deg + options.noise_deg * Vector2d(yaw_noise, pitch_noise);
    sample.measured_dir_camera = ApplyAngularOffsetDeg(sample.true_dir_camera, error_deg);
    sample.blink = blink_index < blinks.size() && blinks[blink_index].start_ns <= t_ns;
    sample.event = sample.blink ? EyeEvent::kBlink : segment.type;
    sample.target_index = segment.target_index;
    samples.push_back(sample);
  }
  return samples;
}

// The event list: segments clipped to end_ns, plus blinks, ordered by start.
std::vector<EyeEventInterval> CollectEvents(const std::vector<Segment>& segments,
                                            const std::vector<Interval>& blinks,
                                            int64_t end_ns) {
  std::vector<EyeEventInterval> events;
  events.reserve(segments.size() + blinks.size());
  for (const Segment& segment : segments) {
    events.push_back({segment.type, segment.start_ns, std::min(segment.end_ns, end_ns),
                      segment.target_index, segment.amplitude_deg});
  }
  for (const Interval& blink : blinks) {
    events.push_back({EyeEvent::kBlink, blink.start_ns, std::min(blink.end_ns, end_ns), -1, 0});
  }
  std::stable_sort(events.begin(), events.end(),
                   [](const EyeEventInterval& a, const EyeEventInterval& b) {
                     return a.start_ns < b.start_ns;
                   });
  return events;
}

absl::Status ValidateInputs(const HeadTrajectory& world_from_camera, int64_t start_ns,
                            int64_t end_ns, const std::vector<GazeTarget>& targets) {
  if (!world_from_camera) {
    return absl::InvalidArgumentError("SimulateEyeMovements: world_from_camera is empty");
  }
  if (end_ns <= start_ns) {
    return absl::InvalidArgumentError(absl::StrCat(
        "SimulateEyeMovements: end_ns ", end_ns, " is not after start_ns ", start_ns));
  }
  for (size_t i = 0; i < targets.size(); ++i) {
    if (!targets[i].p_world.allFinite()) {
      return absl::InvalidArgumentError(
          absl::StrCat("SimulateEyeMovements: target ", i, ": p_world is not finite"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

std::string_view EyeEventName(EyeEvent event) {
  switch (event) {
    case EyeEvent::kFixation: return "fixation";
    case EyeEvent::kSaccade: return "saccade";
    case EyeEvent::kPursuit: return "pursuit";
    case EyeEvent::kBlink: return "blink";
  }
  return "unknown";
}

absl::Status EyeModelOptions::Validate() const {
  A3D_RETURN_IF_ERROR(CheckInRange("EyeModelOptions.gaze_rate_hz", gaze_rate_hz, 1e-3, 2000));
  A3D_RETURN_IF_ERROR(CheckPositive("EyeModelOptions.fixation_duration_median_ms",
                                    fixation_duration_median_ms));
  A3D_RETURN_IF_ERROR(
      CheckNonNegative("EyeModelOptions.fixation_duration_sigma", fixation_duration_sigma));
  // At most the median, so that redrawing short fixations terminates quickly.
  A3D_RETURN_IF_ERROR(CheckInRange("EyeModelOptions.min_fixation_ms", min_fixation_ms, 0,
                                   fixation_duration_median_ms));
  A3D_RETURN_IF_ERROR(CheckNonNegative("EyeModelOptions.noise_deg", noise_deg));
  A3D_RETURN_IF_ERROR(CheckInRange("EyeModelOptions.calibration_bias_deg.x",
                                   calibration_bias_deg.x(), -45, 45));
  A3D_RETURN_IF_ERROR(CheckInRange("EyeModelOptions.calibration_bias_deg.y",
                                   calibration_bias_deg.y(), -45, 45));
  A3D_RETURN_IF_ERROR(CheckPositive("EyeModelOptions.blink_duration_ms", blink_duration_ms));
  // Blinks must fit between blink onsets: rate * duration well below 1.
  A3D_RETURN_IF_ERROR(CheckInRange("EyeModelOptions.blink_rate_hz", blink_rate_hz, 0,
                                   0.5e3 / blink_duration_ms));
  A3D_RETURN_IF_ERROR(
      CheckInRange("EyeModelOptions.pursuit_probability", pursuit_probability, 0, 1));
  A3D_RETURN_IF_ERROR(CheckPositive("EyeModelOptions.pursuit_speed_deg_s", pursuit_speed_deg_s));
  A3D_RETURN_IF_ERROR(CheckInRange("EyeModelOptions.max_orbit_deg", max_orbit_deg, 1, 80));
  A3D_RETURN_IF_ERROR(CheckInRange("EyeModelOptions.max_refixation_offset_deg",
                                   max_refixation_offset_deg, 0, 10));
  return CheckPositive("EyeModelOptions.look_around_distance_m", look_around_distance_m);
}

absl::StatusOr<EyeTrace> SimulateEyeMovements(const EyeModelOptions& options,
                                              const HeadTrajectory& world_from_camera,
                                              int64_t start_ns, int64_t end_ns,
                                              const std::vector<GazeTarget>& targets) {
  A3D_RETURN_IF_ERROR(options.Validate());
  A3D_RETURN_IF_ERROR(ValidateInputs(world_from_camera, start_ns, end_ns, targets));
  const std::vector<Segment> segments =
      GazePlanner(options, world_from_camera, targets, start_ns, end_ns).Plan();
  const std::vector<Interval> blinks = PlanBlinks(options, start_ns, end_ns);
  EyeTrace trace;
  trace.samples = SampleTrace(options, world_from_camera, segments, blinks, start_ns, end_ns);
  trace.events = CollectEvents(segments, blinks, end_ns);
  return trace;
}

Vector2d YawPitchDeg(const Vector3d& dir) {
  return Vector2d(std::atan2(dir.x(), dir.z()),
                  std::atan2(-dir.y(), std::hypot(dir.x(), dir.z()))) *
         kDegPerRad;
}

Vector3d DirectionFromYawPitchDeg(const Vector2d& yaw_pitch_deg) {
  const double yaw = yaw_pitch_deg.x() / kDegPerRad;
  const double pitch = yaw_pitch_deg.y() / kDegPerRad;
  return Vector3d(std::cos(pitch) * std::sin(yaw), -std::sin(pitch),
                  std::cos(pitch) * std::cos(yaw));
}

Vector3d ApplyAngularOffsetDeg(const Vector3d& dir, const Vector2d& yaw_pitch_deg) {
  return DirectionFromYawPitchDeg(YawPitchDeg(dir) + yaw_pitch_deg);
}

double AngleBetweenDeg(const Vector3d& a, const Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * kDegPerRad;
}

double SaccadeDurationMs(double amplitude_deg) { return 2.2 * amplitude_deg + 21.0; }

double SaccadePeakVelocityReferenceDegS(double amplitude_deg) {
  return 500.0 * (1.0 - std::exp(-amplitude_deg / 14.0));
}

double MinimumJerk(double tau) {
  const double t = std::clamp(tau, 0.0, 1.0);
  return t * t * t * (10.0 + t * (-15.0 + 6.0 * t));
}

}  // namespace a3d::sim

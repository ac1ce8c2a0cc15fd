#pragma once
// Eye-movement model of the synthetic ETG generator: given a head (scene-camera) trajectory
// and a schedule of world points to attend, it produces gaze directions in the scene-camera
// frame at the tracker's sample rate, with fixations, saccades, optional smooth pursuit and
// blinks, plus the noise and calibration bias of a real tracker. Deterministic for a seed
// (with a given standard library: it uses std::mt19937 and <random> distributions).
//
// Model, in order of what decides what:
//  - Targets are visited in schedule order, never before their earliest_ns. When a fixation
//    ends and the next target is due and within the orbit range, the eye saccades to it;
//    otherwise it refixates the current target (small landing offsets) or, when it has no
//    target, looks around. So dwell time on a target is set by the schedule, fixation
//    duration by a log-normal distribution.
//  - Orbit range: a gaze direction more than max_orbit_deg from the camera axis is not
//    reachable. A due target outside the range is waited for (the head usually turns
//    toward it); it is skipped once a later target is due too. A fixated point that leaves
//    the range (head turned away) ends the fixation early, and the eye looks around.
//    It looks around until the next target is due; the lost target is not returned to.
//  - During fixations the eye keeps the WORLD point on the fovea while the head moves
//    (vestibulo-ocular reflex), so the direction in the camera frame changes.
//  - Saccade duration follows the main sequence, the velocity profile is minimum-jerk,
//    from the eye-in-head direction at onset to the new point as seen at each moment.
//  - Pursuit (when drawn, for moves to a new target) follows a world point gliding from the
//    old fixation point to the new one: a stand-in for tracking a moving object, since the
//    schedule has only static points.
//  - Blinks are a renewal process laid over the movements (the eye keeps moving under the
//    lid); blink samples must be treated as invalid gaze by consumers.
//
// Directions are unit vectors in the camera frame, OpenCV axes (x right, y down, z forward).
// Angular offsets are (yaw, pitch) in degrees: yaw positive to the right (toward +x), pitch
// positive upward (toward -y).
//
// The sample type lives in a3d::sim and is unrelated to a3d::EyeSample (recording.h).

#include <cstdint>
#include <functional>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/rigid3.h"

namespace a3d::sim {

struct EyeModelOptions {
  double gaze_rate_hz = 30;                 // output sample rate; ETGs: 30 - 200 Hz
  double fixation_duration_median_ms = 250; // log-normal median
  double fixation_duration_sigma = 0.45;    // log-normal shape: std of ln(duration)
  double min_fixation_ms = 80;              // shorter draws are redrawn
  double noise_deg = 0.25;                  // per-sample Gaussian, std per axis (yaw, pitch)
  Eigen::Vector2d calibration_bias_deg = {0.4, -0.3};  // (yaw, pitch) added to every sample
  double blink_rate_hz = 0.25;              // mean blinks per second; 0 disables blinks
  double blink_duration_ms = 150;
  double pursuit_probability = 0.0;         // share of moves to a new target made by pursuit
  // Mean angular speed of a pursuit movement; its minimum-jerk peak is 1.875x this, kept
  // below the ~30 deg/s up to which pursuit gain stays near 1 (Meyer, Lasker & Robinson
  // 1985, Vision Res 25:561).
  double pursuit_speed_deg_s = 15;
  double max_orbit_deg = 35;                // reachable gaze: angle from the camera axis
  double max_refixation_offset_deg = 1.0;   // landing offsets from a target, at most this
  double look_around_distance_m = 2.0;      // distance of the points the model looks around at
  uint32_t seed = 1;

  absl::Status Validate() const;
};

// One point to attend. The schedule is a vector visited in order.
struct GazeTarget {
  Eigen::Vector3d p_world = Eigen::Vector3d::Zero();
  int64_t earliest_ns = 0;  // the eye does not move to it before this time
  int roi_id = -1;          // -1 for "looking around" points
};

enum class EyeEvent { kFixation, kSaccade, kPursuit, kBlink };

// "fixation", "saccade", "pursuit", "blink" (the RecordingEvent kinds).
std::string_view EyeEventName(EyeEvent event);

struct EyeSample {
  int64_t timestamp_ns = 0;
  Eigen::Vector3d true_dir_camera = Eigen::Vector3d::UnitZ();      // unit, noise-free
  Eigen::Vector3d measured_dir_camera = Eigen::Vector3d::UnitZ();  // with noise + bias
  bool blink = false;
  EyeEvent event = EyeEvent::kFixation;  // kBlink whenever blink is set
  // Index into the target schedule during fixations on a target; -1 during saccades,
  // pursuit and fixations on look-around points the model chose itself. Kept during blinks.
  int target_index = -1;
};

// An interval [start_ns, end_ns). Fixations, saccades and pursuits tile the simulated span;
// blinks overlap them.
struct EyeEventInterval {
  EyeEvent type = EyeEvent::kFixation;
  int64_t start_ns = 0;
  int64_t end_ns = 0;
  int target_index = -1;     // as in EyeSample; -1 for saccades, pursuits and blinks
  double amplitude_deg = 0;  // saccades and pursuits: angle moved, measured at the start
};

struct EyeTrace {
  std::vector<EyeSample> samples;        // at gaze_rate_hz from start_ns through end_ns
  std::vector<EyeEventInterval> events;  // ordered by start_ns
};

using HeadTrajectory = std::function<Rigid3d(int64_t timestamp_ns)>;

// Simulates gaze over [start_ns, end_ns]. Sample k is at start_ns + round(k * 1e9 / rate).
// Errors: invalid options, an empty trajectory, end_ns <= start_ns, a non-finite target.
absl::StatusOr<EyeTrace> SimulateEyeMovements(const EyeModelOptions& options,
                                              const HeadTrajectory& world_from_camera,
                                              int64_t start_ns, int64_t end_ns,
                                              const std::vector<GazeTarget>& targets);

// ---- Angles and saccade kinematics (exposed for the generator and tests) ----

// (yaw, pitch) of a direction in degrees (see the convention above); dir need not be unit.
Eigen::Vector2d YawPitchDeg(const Eigen::Vector3d& dir);
// Unit direction with the given (yaw, pitch) in degrees.
Eigen::Vector3d DirectionFromYawPitchDeg(const Eigen::Vector2d& yaw_pitch_deg);
// `dir` turned by (yaw, pitch) degrees in the yaw/pitch parametrisation: the result's
// YawPitchDeg is YawPitchDeg(dir) + yaw_pitch_deg (for |pitch| < 90). Unit length.
Eigen::Vector3d ApplyAngularOffsetDeg(const Eigen::Vector3d& dir,
                                      const Eigen::Vector2d& yaw_pitch_deg);
// Angle between two directions in degrees.
double AngleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b);

// Main sequence: duration_ms = 2.2 * amplitude_deg + 21 (Carpenter 1988, "Movements of the
// Eyes", 2nd ed.; Baloh et al. 1975, Neurology 25:1065).
double SaccadeDurationMs(double amplitude_deg);
// Peak velocity main sequence Vp = 500 * (1 - exp(-A / 14)) deg/s (exponential fit as in
// Baloh et al. 1975). Used as a plausibility reference, not enforced: with the durations
// above even the mean velocity A / D exceeds it below ~6 deg, so no profile can meet both.
double SaccadePeakVelocityReferenceDegS(double amplitude_deg);
// Minimum-jerk position profile (Flash & Hogan 1985): fraction of the movement done at
// normalised time tau in [0, 1]; 10 tau^3 - 15 tau^4 + 6 tau^5. Peak speed is
// kMinimumJerkPeakFactor * amplitude / duration, at tau = 0.5.
double MinimumJerk(double tau);
inline constexpr double kMinimumJerkPeakFactor = 1.875;

}  // namespace a3d::sim

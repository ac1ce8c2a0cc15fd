#pragma once
// The glasses' IMU carries the pose through the frames vision lost (localize-recording,
// issue 7's "tracking across image blur and uncharted areas"). Eye-tracking glasses (Pupil
// Labs Neon, Tobii Pro Glasses 2 and 3) record a gyroscope and an accelerometer beside the
// scene video; a lost stretch with localized frames on both sides (a blank wall the scan
// never saw, a smeared turn) is filled from them:
//   - calibration, from the localized frames of the same recording (no device data sheet
//     needed): the rotation from the IMU's axes to the scene camera's (Kabsch on the angular
//     velocities that vision and the gyroscope measure over the same short windows) and the
//     gyroscope's bias; then the world's gravity in the model's frame and the accelerometer's
//     bias, by least squares on second differences of the localized positions against the
//     same double integral of the accelerometer;
//   - orientation through a gap: the gyroscope integrated from the frame before it; what it
//     misses at the frame after (left-over bias, noise) is taken out in proportion to time;
//   - position through a gap: the accelerometer in world axes (with the orientation above),
//     minus gravity, integrated twice; the localized frames on both sides (up to
//     anchor_window_s each) fix its start, its initial velocity and a constant acceleration
//     error by a least-squares quadratic per axis, so neither the velocity nor a gravity or
//     bias residue has to be known exactly;
//   - when the gyroscope misses the frame after from the frame before by more than vision's
//     own noise, the fill starts from an earlier frame (up to max_replace_s) from which it
//     meets it, and replaces the drifting vision poses between;
//   - between two frames a full search found (relocalized), the flow's poses drift: each
//     re-anchoring in a turn inherits the pose's error. The gyroscope from the first search,
//     corrected onto the second, and the accelerometer fitted to the searched frames around
//     them give the IMU's poses for the tracked frames between; they replace vision's where
//     its rotation strays from the gyroscope's by more than drift_replace_above_deg
//     (replace_drift); tracked frames with a search on one side only are lost again where
//     they stray from the gyroscope by more than drift_refuse_above_deg;
//   - a gap is left lost when the IMU does not cover it, it is longer than max_gap_s, fewer
//     than min_anchor_frames frames are localized on either side, or the IMU disagrees with
//     vision at its ends by more than the thresholds (a bad relocalization or calibration):
//     an inertial pose is never made up against what vision says.
// Assumes the IMU and the video share one clock (true of Neon and of the Tobii glasses,
// which stamp both streams on the device) and that a gyroscope sample at t holds the mean
// angular velocity over the interval ending at t.
// Written by hand: no library at hand preintegrates an IMU between vision poses of another
// localizer (GTSAM and Basalt would, neither is packaged in Debian 12 for this use).

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/statusor.h"
#include "core/capture/recording.h"
#include "core/localization/localizer.h"

namespace a3d::localization {

// One IMU sample in the IMU's own axes.
struct ImuSample {
  int64_t timestamp_ns = 0;
  Eigen::Vector3d gyro_rad_s = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel_m_s2 = Eigen::Vector3d::Zero();  // specific force (gravity reads +1 g up)
};

struct ImuSamples {
  std::vector<ImuSample> samples;  // time order
  int skipped_rows = 0;            // rows with a value that is not finite
};

// The samples of a recording's "imu" stream (docs/formats.md): columns gyro_{x,y,z}_deg_s or
// _rad_s and accel_{x,y,z}_g or _m_s2; other columns (Neon's quaternion) are ignored. Rows
// with a non-finite value are skipped and counted. InvalidArgument naming the stream and the
// missing column, or a timestamp that goes back.
absl::StatusOr<ImuSamples> ImuSamplesFromStream(const ExtraStream& stream);

struct InertialFillOptions {
  double max_gap_s = 10;              // longer lost stretches stay lost
  double anchor_window_s = 1.0;       // localized frames used on each side of a gap
  int min_anchor_frames = 3;          // at least this many on each side
  double max_imu_interval_s = 0.05;   // a longer pause in the IMU stream inside a gap: not filled
  // Calibration windows: angular velocity over this many frame intervals; second differences
  // of the position over this span on each side.
  int rotation_window_frames = 3;
  double accel_window_s = 0.5;
  // The gyroscope cloud must spread at least this much (the second-largest standard
  // deviation of its angular velocities) for the IMU-to-camera rotation to be determined.
  double min_rotation_excitation_deg_s = 5;
  // After the fit, the RMS difference of the angular velocities must stay under this.
  double max_rotation_residual_deg_s = 10;
  // Gravity must come out within this share of 9.81 m/s^2.
  double max_gravity_error_ratio = 0.05;
  // At a gap's end: the integrated orientation must meet the frame after within this angle,
  // and the anchors' positions must fit the quadratic within this RMS.
  double max_end_rotation_mismatch_deg = 3;
  // When it misses by more than replace_above_mismatch_deg (vision's own noise is below), the
  // fill starts from an earlier frame, up to max_replace_s before the gap: the latest one from
  // which the gyroscope meets the frame after within replace_start_tolerance_deg of the best
  // start's mismatch. It replaces the vision poses in between: tracking drifts as it degrades
  // into a loss. On the sim's paper P01, vision's last 9 frames before the blank wall drifted
  // from 1 to 3.4 deg; with the guided search, its last 17 frames (0.7 s) from 0.2 to 2.1 deg,
  // and the frame before missed by 1.5 deg. The windows were chosen with these cases in view.
  double replace_above_mismatch_deg = 1;
  double replace_start_tolerance_deg = 0.25;
  double max_replace_s = 1.0;
  double max_anchor_position_rms_m = 0.05;
  // Drift between searches: the tracked frames between two frames a full search found (up to
  // drift_max_s apart) get the IMU's poses when vision's rotation strays from the gyroscope's
  // (integrated from the first search, corrected onto the second) by more than
  // drift_replace_above_deg anywhere between. The positions are the accelerometer's, fitted
  // to the searched frames within drift_anchor_window_s on each side (at least
  // drift_min_anchor_frames on each). Flow chained through a turn inherits the pose's error
  // at every re-anchoring: on the sim's paper P01 it drifted to 2 deg and 6 cm between two
  // searches 1.7 s apart, where the gyroscope's error over that time is about 0.02 deg. In a
  // fast blurred head turn the searches can fail for longer while the guided search holds on
  // to a look-alike facing: 3.9 deg off over 3.3 s on the eye-height model (P01 at 31-34 s),
  // so stretches up to 6 s are examined (3 s before; docs/benchmarks.md, issue 7).
  bool replace_drift = true;
  double drift_max_s = 6.0;
  double drift_anchor_window_s = 1.0;
  int drift_min_anchor_frames = 2;
  double drift_max_end_mismatch_deg = 1.0;  // more: a search is wrong, or the calibration
  double drift_replace_above_deg = 0.25;
  // Tracked frames with a searched frame on one side only (the backward fill's frames before
  // a recording's first search, flow running into a loss that stays lost) have no second
  // search to fit the IMU to: from the first that strays from the gyroscope (integrated from
  // the search) by more than this, they are lost again. On the sim's paper P01 the flow
  // filled back from the first search into the smeared start turn, 4.9-7.8 deg off.
  double drift_refuse_above_deg = 2.0;
};

struct ImuCalibration {
  Eigen::Quaterniond camera_from_imu = Eigen::Quaterniond::Identity();
  Eigen::Vector3d gyro_bias_rad_s = Eigen::Vector3d::Zero();  // IMU axes
  Eigen::Vector3d gravity_world_m_s2 = Eigen::Vector3d::Zero();  // the model's world frame
  Eigen::Vector3d accel_bias_m_s2 = Eigen::Vector3d::Zero();  // IMU axes
  int rotation_windows = 0;             // used in the rotation fit (after outliers)
  double rotation_residual_deg_s = 0;   // RMS after the fit
  double rotation_excitation_deg_s = 0;
  int accel_windows = 0;
  double accel_residual_m_s2 = 0;       // RMS after the fit
};

// Calibrates the IMU against the localized frames. FailedPrecondition (saying why) when the
// frames or the IMU are too few, the head did not turn enough, or the fit fails its checks.
absl::StatusOr<ImuCalibration> CalibrateImu(const std::vector<FrameLocalization>& frames,
                                            const std::vector<ImuSample>& imu, const InertialFillOptions& options);

struct InertialGap {
  size_t first_frame = 0;  // index of the first lost frame
  size_t frames = 0;
  double seconds = 0;      // from the frame before to the frame after
  bool filled = false;
  std::string reason;      // why not, when not filled
  size_t replaced_frames = 0;  // vision frames before it that the fill replaced (max_replace_s)
  double end_rotation_mismatch_deg = 0;
  double anchor_position_rms_m = 0;
};

// Tracked frames between two searched frames (InertialFillOptions::replace_drift).
struct InertialDriftStretch {
  size_t first_frame = 0;  // the first frame after the search
  size_t frames = 0;       // tracked frames up to the next search
  double seconds = 0;      // from search to search
  bool replaced = false;
  std::string reason;      // why not, when not replaced
  double max_vision_deviation_deg = 0;  // vision's rotation against the gyroscope's
  double end_rotation_mismatch_deg = 0;
  double anchor_position_rms_m = 0;
};

struct InertialFillReport {
  ImuCalibration calibration;
  std::vector<InertialGap> gaps;  // every lost stretch, filled or not, in time order
  int filled_frames = 0;    // lost frames filled
  int replaced_frames = 0;  // vision frames replaced (InertialGap::replaced_frames)
  std::vector<InertialDriftStretch> drift;  // every stretch up to drift_max_s, in time order
  int drift_replaced_frames = 0;
  int drift_refused_frames = 0;  // one-sided tracked frames lost again (drift_refuse_above_deg)
};

// Fills the lost stretches of `frames` (in time order, as SequenceLocalizer::results() gives
// them) from the IMU: filled frames become kTracked with `inertial` set, their inliers 0; so
// do the vision frames a fill replaced (InertialGap::replaced_frames) and the drifted ones
// between searches (replace_drift; after the gaps are filled).
// The calibration errors of CalibrateImu are returned (frames untouched).
absl::StatusOr<InertialFillReport> FillLostFramesFromImu(std::vector<FrameLocalization>* frames,
                                                         const std::vector<ImuSample>& imu,
                                                         const InertialFillOptions& options);

}  // namespace a3d::localization

#pragma once
// The inertial measurement unit of the synthetic eye-tracking glasses: a gyroscope and an
// accelerometer rigidly mounted on the frame, as on Pupil Labs Neon and Tobii Pro Glasses.
// Both are sampled from the head path (the scene camera's world_from_camera track) with a
// constant per-axis bias and white noise per sample, in the IMU's own axes, which are not
// the camera's (camera_from_imu below): x right, y forward, z up, with the scene camera
// pitched down against them, as on Neon. Deterministic for a seed (with a given standard
// library).
//
// Default noise, of a consumer MEMS IMU such as Bosch's BMI085 (Neon) at 100 Hz:
//  - gyroscope: noise density 0.014 deg/s/sqrt(Hz), i.e. 0.14 deg/s per 100 Hz sample; a
//    turn-on bias of a few tenths of a deg/s per axis (datasheet: +-1 deg/s at most);
//  - accelerometer: noise density 160 ug/sqrt(Hz), i.e. 1.6 mg per sample; a bias of
//    around 10 mg per axis (datasheet: +-20 mg at most).

#include <cstdint>

#include "absl/status/status.h"
#include "core/capture/recording.h"
#include "core/geometry/rigid3.h"
#include "core/sim/trajectories.h"

namespace a3d::sim {

struct ImuOptions {
  double rate_hz = 100;               // 0: no IMU stream
  double gyro_noise_deg_s = 0.14;     // per-sample Gaussian noise, each axis
  double gyro_bias_deg_s = 0.3;       // std of the constant bias, each axis
  double accel_noise_g = 0.0016;      // per-sample Gaussian noise, each axis
  double accel_bias_g = 0.01;         // std of the constant bias, each axis
  // The scene camera's pitch down against the IMU's forward axis, degrees.
  double camera_pitch_down_deg = 12;
  uint32_t seed = 1;

  absl::Status Validate() const;
};

// Standard gravity, m/s^2 (the accelerometer's g).
inline constexpr double kStandardGravityMS2 = 9.80665;

// The rotation taking IMU axes to the scene camera's (OpenCV: x right, y down, z forward).
Eigen::Quaterniond CameraFromImu(const ImuOptions& options);

// Stream "imu" with columns gyro_x_deg_s, gyro_y_deg_s, gyro_z_deg_s, accel_x_g, accel_y_g,
// accel_z_g (the neutral recording's IMU columns, as Neon's import writes them), sampled at
// rate_hz from start_ns through end_ns (sample k at start_ns + round(k * 1e9 / rate_hz)).
// A sample at t holds the mean angular velocity over the sample interval ending at t (the
// rotation from t - dt to t) and the specific force at t (acceleration minus gravity, world z
// up, from the second difference of the head position over dt, kept inside the head path at
// its ends), both in IMU axes.
// Options must be valid (checked: call Validate() on user input first).
ExtraStream SimulateImu(const ImuOptions& options, const PoseTrack& head, int64_t start_ns, int64_t end_ns);

}  // namespace a3d::sim

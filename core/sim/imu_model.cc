#include "core/sim/imu_model.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "core/sim/model_util.h"

namespace a3d::sim {
namespace {

constexpr double kDegPerRad = 180.0 / M_PI;

// Stream numbers apart from the EDA model's (1-3), which draws from the same participant seed.
enum class Stream : uint32_t { kBias = 101, kNoise = 102 };

}  // namespace

absl::Status ImuOptions::Validate() const {
  A3D_RETURN_IF_ERROR(CheckInRange("ImuOptions.rate_hz", rate_hz, 0, 2000));
  A3D_RETURN_IF_ERROR(CheckNonNegative("ImuOptions.gyro_noise_deg_s", gyro_noise_deg_s));
  A3D_RETURN_IF_ERROR(CheckNonNegative("ImuOptions.gyro_bias_deg_s", gyro_bias_deg_s));
  A3D_RETURN_IF_ERROR(CheckNonNegative("ImuOptions.accel_noise_g", accel_noise_g));
  A3D_RETURN_IF_ERROR(CheckNonNegative("ImuOptions.accel_bias_g", accel_bias_g));
  return CheckInRange("ImuOptions.camera_pitch_down_deg", camera_pitch_down_deg, -90, 90);
}

Eigen::Quaterniond CameraFromImu(const ImuOptions& options) {
  // IMU x right, y forward, z up -> camera x right, y down, z forward (level), then the
  // camera pitched down: a rotation about its x axis.
  Eigen::Matrix3d level_camera_from_imu;
  level_camera_from_imu << 1, 0, 0,  //
      0, 0, -1,                      //
      0, 1, 0;
  const Eigen::AngleAxisd pitch_down(-options.camera_pitch_down_deg / kDegPerRad, Eigen::Vector3d::UnitX());
  // A camera pitched down sees the IMU's forward axis above its own: camera_from_imu =
  // camera_from_level * level_from_imu, camera_from_level = the inverse of the pitch.
  return Eigen::Quaterniond(pitch_down.inverse().toRotationMatrix() * level_camera_from_imu).normalized();
}

ExtraStream SimulateImu(const ImuOptions& options, const PoseTrack& head, int64_t start_ns, int64_t end_ns) {
  ExtraStream stream;
  stream.name = "imu";
  stream.columns = {"gyro_x_deg_s", "gyro_y_deg_s", "gyro_z_deg_s", "accel_x_g", "accel_y_g", "accel_z_g"};
  if (options.rate_hz <= 0) return stream;
  std::mt19937 bias_rng = MakeRandomStream(options.seed, static_cast<uint32_t>(Stream::kBias));
  std::mt19937 noise_rng = MakeRandomStream(options.seed, static_cast<uint32_t>(Stream::kNoise));
  std::normal_distribution<double> unit_normal(0.0, 1.0);
  const Eigen::Vector3d gyro_bias_deg_s = options.gyro_bias_deg_s * Eigen::Vector3d(unit_normal(bias_rng),
                                                                                    unit_normal(bias_rng),
                                                                                    unit_normal(bias_rng));
  const Eigen::Vector3d accel_bias_g = options.accel_bias_g * Eigen::Vector3d(unit_normal(bias_rng),
                                                                              unit_normal(bias_rng),
                                                                              unit_normal(bias_rng));
  const Eigen::Quaterniond imu_from_camera = CameraFromImu(options).inverse();
  const int64_t dt_ns = std::llround(1e9 / options.rate_hz);
  const double dt_s = 1e-9 * static_cast<double>(dt_ns);
  const Eigen::Vector3d gravity_world(0, 0, -kStandardGravityMS2);
  for (int64_t k = 0;; ++k) {
    const int64_t t_ns = SampleTimestampNs(start_ns, k, options.rate_hz);
    if (t_ns > end_ns) break;
    const Rigid3d world_from_camera = head.Pose(t_ns);
    const Rigid3d before = head.Pose(t_ns - dt_ns);
    // Body rate: the rotation over the interval, in the camera's axes at its end.
    const Eigen::Vector3d omega_camera = RotationVector(before.rotation.inverse() * world_from_camera.rotation) / dt_s;
    // The second difference stays inside the track: the pose is held beyond its ends, which
    // would read as a jump in velocity.
    const int64_t centre_ns = std::clamp(t_ns, head.start_ns() + dt_ns, std::max(head.start_ns() + dt_ns, head.end_ns() - dt_ns));
    const Eigen::Vector3d accel_world = (head.Pose(centre_ns + dt_ns).translation - 2 * head.Pose(centre_ns).translation +
                                         head.Pose(centre_ns - dt_ns).translation) /
                                        (dt_s * dt_s);
    const Eigen::Vector3d specific_force_camera =
        world_from_camera.rotation.inverse() * (accel_world - gravity_world);
    const Eigen::Vector3d gyro_deg_s = kDegPerRad * (imu_from_camera * omega_camera) + gyro_bias_deg_s;
    const Eigen::Vector3d accel_g = imu_from_camera * specific_force_camera / kStandardGravityMS2 + accel_bias_g;
    stream.timestamps_ns.push_back(t_ns);
    for (int axis = 0; axis < 3; ++axis) {
      stream.values.push_back(gyro_deg_s[axis] + options.gyro_noise_deg_s * unit_normal(noise_rng));
    }
    for (int axis = 0; axis < 3; ++axis) {
      stream.values.push_back(accel_g[axis] + options.accel_noise_g * unit_normal(noise_rng));
    }
  }
  return stream;
}

}  // namespace a3d::sim

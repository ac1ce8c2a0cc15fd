#include "core/sim/imu_model.h"

#include <cmath>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace a3d::sim {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

constexpr int64_t kS = 1'000'000'000;
constexpr double kDegPerRad = 180.0 / M_PI;

ImuOptions NoiseFree() {
  ImuOptions options;
  options.gyro_noise_deg_s = 0;
  options.gyro_bias_deg_s = 0;
  options.accel_noise_g = 0;
  options.accel_bias_g = 0;
  return options;
}

// A level camera facing world +x (x right = -y, y down = -z, z forward = +x), turning about
// world z at `yaw_rate_deg_s` and moving along +x at `speed_m_s`, sampled at 100 Hz.
PoseTrack TurningHead(double yaw_rate_deg_s, double speed_m_s, double seconds) {
  Eigen::Matrix3d level;
  level << 0, 0, 1,  //
      -1, 0, 0,      //
      0, -1, 0;
  std::vector<TimedPose> samples;
  for (int k = 0; k <= seconds * 100; ++k) {
    const double t = 0.01 * k;
    const Eigen::AngleAxisd yaw(yaw_rate_deg_s * t / kDegPerRad, Eigen::Vector3d::UnitZ());
    samples.push_back({kS + k * 10'000'000, Rigid3d(Eigen::Quaterniond(yaw.toRotationMatrix() * level),
                                                    Eigen::Vector3d(speed_m_s * t, 0, 1.6))});
  }
  return PoseTrack(samples);
}

Eigen::Vector3d Row(const ExtraStream& stream, size_t row, int first_column) {
  const double* v = stream.values.data() + row * stream.columns.size() + first_column;
  return Eigen::Vector3d(v[0], v[1], v[2]);
}

TEST(ImuModelTest, WritesTheNeutralRecordingsImuColumnsAtItsRate) {
  const ExtraStream stream = SimulateImu(ImuOptions(), TurningHead(0, 0, 2), kS, 2 * kS);
  EXPECT_EQ(stream.name, "imu");
  EXPECT_THAT(stream.columns,
              ElementsAre("gyro_x_deg_s", "gyro_y_deg_s", "gyro_z_deg_s", "accel_x_g", "accel_y_g", "accel_z_g"));
  ASSERT_EQ(stream.timestamps_ns.size(), 101u);  // 1 s at 100 Hz, both ends
  EXPECT_EQ(stream.timestamps_ns[1] - stream.timestamps_ns[0], 10'000'000);
  EXPECT_EQ(stream.values.size(), 101u * 6);
}

TEST(ImuModelTest, AtRestTheAccelerometerReadsOneGUpInImuAxes) {
  const ExtraStream stream = SimulateImu(NoiseFree(), TurningHead(0, 0, 2), kS + kS / 10, 2 * kS);
  // Up is the level camera's -y; the IMU sees it through imu_from_camera.
  const Eigen::Vector3d up_imu = CameraFromImu(NoiseFree()).inverse() * Eigen::Vector3d(0, -1, 0);
  for (size_t row = 0; row < stream.timestamps_ns.size(); ++row) {
    EXPECT_LT((Row(stream, row, 3) - up_imu).norm(), 1e-9) << "row " << row;
    EXPECT_LT(Row(stream, row, 0).norm(), 1e-9) << "row " << row;
  }
  // The camera pitched 12 deg down against the IMU: the IMU's z axis leans off up by 12 deg.
  EXPECT_NEAR(std::acos(up_imu.z()) * kDegPerRad, 12, 1e-9);
}

TEST(ImuModelTest, TheGyroscopeIntegratesToTheHeadsTurn) {
  const PoseTrack head = TurningHead(30, 1.0, 3);
  const ImuOptions options = NoiseFree();
  const ExtraStream stream = SimulateImu(options, head, kS, 4 * kS);
  const Eigen::Quaterniond camera_from_imu = CameraFromImu(options);
  Eigen::Quaterniond rotation = head.Pose(kS).rotation;
  for (size_t row = 1; row < stream.timestamps_ns.size(); ++row) {
    const Eigen::Vector3d omega_camera = camera_from_imu * Row(stream, row, 0) / kDegPerRad;
    rotation = rotation * Eigen::Quaterniond(Eigen::AngleAxisd(omega_camera.norm() * 0.01, omega_camera.normalized()));
  }
  EXPECT_LT(rotation.angularDistance(head.Pose(4 * kS).rotation) * kDegPerRad, 1e-6);
  // 30 deg/s about world up: the level camera's -y.
  EXPECT_NEAR((camera_from_imu * Row(stream, 50, 0)).y(), -30, 1e-6);
}

TEST(ImuModelTest, BiasAndNoiseAreSeededAndOfTheRequestedSize) {
  ImuOptions options;
  options.gyro_bias_deg_s = 0;
  options.accel_bias_g = 0;
  const PoseTrack head = TurningHead(0, 0, 20);
  const ExtraStream a = SimulateImu(options, head, kS, 20 * kS);
  EXPECT_EQ(a.values, SimulateImu(options, head, kS, 20 * kS).values);
  options.seed = 2;
  EXPECT_NE(a.values, SimulateImu(options, head, kS, 20 * kS).values);
  double sum_squares = 0;
  for (size_t row = 0; row < a.timestamps_ns.size(); ++row) sum_squares += Row(a, row, 0).squaredNorm();
  EXPECT_NEAR(std::sqrt(sum_squares / (3 * a.timestamps_ns.size())), ImuOptions().gyro_noise_deg_s, 0.01);
}

TEST(ImuModelTest, ValidateNamesTheField) {
  ImuOptions options;
  options.gyro_noise_deg_s = -1;
  EXPECT_THAT(std::string(options.Validate().message()), HasSubstr("gyro_noise_deg_s"));
  options = ImuOptions();
  options.rate_hz = 0;
  EXPECT_TRUE(options.Validate().ok()) << "0 turns the IMU off";
  EXPECT_TRUE(SimulateImu(options, TurningHead(0, 0, 1), kS, 2 * kS).timestamps_ns.empty());
}

}  // namespace
}  // namespace a3d::sim

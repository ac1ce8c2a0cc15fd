#include "core/scan/trajectory_log.h"

#include <random>

#include "core/scan/scan_testing.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

using ::a3d::testing::ExpectErrorAt;

constexpr char kTwoPoses[] =
    "0 0 1\n"
    "1 0 0 0\n"
    "0 1 0 0\n"
    "0 0 1 0\n"
    "0 0 0 1\n"
    "1 1 2\n"
    "0.99999139 -0.00001393 0.00415030 0.00118646\n"
    "-0.00003622 0.99992698 0.01208406 -0.02351636\n"
    "-0.00415016 -0.01208411 0.99991837 -0.00144057\n"
    "0 0 0 1\n";

std::string WithLine(int line_number, std::string_view replacement) {
  return testing::ReplaceLine(kTwoPoses, line_number, replacement);
}

TEST(TrajectoryLogTest, ParsesPoses) {
  absl::StatusOr<std::vector<LogPose>> poses = ParseTrajectoryLog(kTwoPoses, "trajectory.log");
  ASSERT_TRUE(poses.ok()) << poses.status();
  ASSERT_EQ(poses->size(), 2u);
  EXPECT_EQ((*poses)[1].frame_id, 1);
  EXPECT_NEAR((*poses)[1].world_from_camera.translation.y(), -0.02351636, 1e-12);
}

TEST(TrajectoryLogTest, RoundTripsExactly) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> unit(-1, 1);
  std::vector<LogPose> poses;
  for (int i = 0; i < 50; ++i) {
    poses.push_back({i, Rigid3d(Eigen::Quaterniond(unit(rng), unit(rng), unit(rng), unit(rng)),
                                Eigen::Vector3d(unit(rng), unit(rng), unit(rng)) * 5)});
  }
  testing::TempDir dir;
  ASSERT_TRUE(WriteTrajectoryLog(dir / "trajectory.log", poses).ok());
  absl::StatusOr<std::vector<LogPose>> read = ReadTrajectoryLog(dir / "trajectory.log");
  ASSERT_TRUE(read.ok()) << read.status();
  ASSERT_EQ(read->size(), poses.size());
  for (size_t i = 0; i < poses.size(); ++i) {
    EXPECT_EQ((*read)[i].frame_id, poses[i].frame_id);
    EXPECT_LT(((*read)[i].world_from_camera.ToMatrix() - poses[i].world_from_camera.ToMatrix())
                  .cwiseAbs()
                  .maxCoeff(),
              1e-9);
  }
}

TEST(TrajectoryLogTest, TruncatedMatrixNamesFrameAndLine) {
  const std::string text =
      std::string(kTwoPoses).substr(0, std::string(kTwoPoses).rfind("-0.00415"));
  const absl::Status status = ParseTrajectoryLog(text, "trajectory.log").status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "trajectory.log", 8);
  EXPECT_NE(status.message().find("frame 1: incomplete matrix, the file ends after 2 of 4 rows"),
            std::string_view::npos)
      << status;
}

TEST(TrajectoryLogTest, MissingRowIsReported) {
  // Row 3 of frame 0 dropped: the next metadata line is read as a row.
  std::string text = WithLine(4, "");
  const absl::Status status = ParseTrajectoryLog(text, "trajectory.log").status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "trajectory.log", 6);
  EXPECT_NE(status.message().find("expected 4 numbers, found 3"), std::string_view::npos) << status;
}

TEST(TrajectoryLogTest, LastRowMustBeHomogeneous) {
  const absl::Status status =
      ParseTrajectoryLog(WithLine(10, "0 0 1 1"), "trajectory.log").status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "trajectory.log", 10);
  EXPECT_NE(status.message().find("last matrix row must be 0 0 0 1"), std::string_view::npos)
      << status;
}

TEST(TrajectoryLogTest, RotationMustBeOrthonormal) {
  const absl::Status status =
      ParseTrajectoryLog(WithLine(3, "0 1.2 0 0"), "trajectory.log").status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "trajectory.log", 2);
  EXPECT_NE(status.message().find("trajectory.log:2-4: frame 0: rotation is not orthonormal"),
            std::string_view::npos)
      << status;
  const absl::Status reflection =
      ParseTrajectoryLog(WithLine(4, "0 0 -1 0"), "trajectory.log").status();
  EXPECT_NE(reflection.message().find("reflection"), std::string_view::npos) << reflection;
}

TEST(TrajectoryLogTest, NonFiniteAndGarbledLinesAreRejected) {
  absl::Status status = ParseTrajectoryLog(WithLine(8, "0 1 nan 0"), "trajectory.log").status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "trajectory.log", 8);
  EXPECT_NE(status.message().find("column 3: 'nan' is not a finite number"), std::string_view::npos)
      << status;
  status = ParseTrajectoryLog(WithLine(6, "1 one 2"), "trajectory.log").status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "trajectory.log", 6);
  EXPECT_NE(status.message().find("metadata line 'id id next'"), std::string_view::npos) << status;
  EXPECT_EQ(ParseTrajectoryLog("\n\n", "trajectory.log").status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(TrajectoryLogTest, ReadsLivingRoomTrajectory) {
  A3D_REQUIRE_SHARED_DATA(dir, "rgbd/livingroom1_micro");
  absl::StatusOr<std::vector<LogPose>> poses = ReadTrajectoryLog(dir / "open3d_trajectory.log");
  ASSERT_TRUE(poses.ok()) << poses.status();
  ASSERT_EQ(poses->size(), 211u);
  EXPECT_EQ(poses->front().frame_id, 0);
  EXPECT_EQ(poses->back().frame_id, 210);
  EXPECT_LT((poses->front().world_from_camera.ToMatrix() - Eigen::Matrix4d::Identity())
                .cwiseAbs()
                .maxCoeff(),
            1e-12);
  EXPECT_NEAR(poses->back().world_from_camera.translation.x(), 0.94759931, 1e-12);
}

}  // namespace
}  // namespace a3d

#include "core/scan/tum_format.h"

#include "core/scan/scan_testing.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

using ::a3d::testing::ExpectErrorAt;
using ::a3d::testing::TempDir;
using ::a3d::testing::WriteTextFile;

constexpr char kHeader[] = "# color images\n# file: 'x.bag'\n# timestamp filename\n";

// A list of `count` lines "1305031102.1 rgb/1.png", 0.1 s apart, after the 3-line header.
std::string ListText(int count) {
  std::string text = kHeader;
  for (int i = 0; i < count; ++i) {
    text += "1305031102." + std::to_string(i) + " rgb/" + std::to_string(i) + ".png\n";
  }
  return text;
}

TEST(TumFileListTest, ParsesCommentsAndAnUncommentedHeader) {
  absl::StatusOr<std::vector<TimedFile>> files = ParseTumFileList(
      "# color images\ntimestamp filename\n1305031102.175304 rgb/a.png\n\n"
      "1305031102.211214\trgb/b.png\n",
      "rgb.txt");
  ASSERT_TRUE(files.ok()) << files.status();
  ASSERT_EQ(files->size(), 2u);
  EXPECT_EQ((*files)[0].timestamp_ns, 1'305'031'102'175'304'000);
  EXPECT_EQ((*files)[0].path, "rgb/a.png");
  EXPECT_EQ((*files)[1].timestamp_ns, 1'305'031'102'211'214'000);
}

TEST(TumFileListTest, GarbledLineNamesFileAndLine) {
  std::string text = ListText(5);  // lines 4..8
  text.replace(text.find("1305031102.3 rgb/3.png"), 22, "1305031102.3 rgb/3.png extra");
  const absl::Status status = ParseTumFileList(text, "rgb.txt").status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "rgb.txt", 7);
  EXPECT_NE(status.message().find("expected 'timestamp filename'"), std::string_view::npos)
      << status;
}

TEST(TumFileListTest, NonNumericTimestampNamesTheField) {
  std::string text = ListText(3) + "13050311O3.5 rgb/x.png\n";
  const absl::Status status = ParseTumFileList(text, "depth.txt").status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "depth.txt", 7);
  EXPECT_NE(status.message().find("timestamp '13050311O3.5' is not a number"),
            std::string_view::npos)
      << status;
}

TEST(TumFileListTest, NonMonotonicTimestampNamesBothLines) {
  std::string text = ListText(8) + "1305031102.2 depth/late.png\n";  // line 12
  const absl::Status status = ParseTumFileList(text, "depth.txt").status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "depth.txt", 12);
  EXPECT_NE(status.message().find("timestamp 1305031102.2 is not after the previous "
                                  "1305031102.7 (line 11)"),
            std::string_view::npos)
      << status;
}

TEST(TumTrajectoryTest, ParsesPoses) {
  absl::StatusOr<std::vector<TimedPose>> poses = ParseTumTrajectory(
      "# ground truth\ntimestamp tx ty tz qx qy qz qw\n"
      "1305031098.6659 1.3563 0.6305 1.6380 0.6132 0.5962 -0.3311 -0.3986\n",
      "groundtruth.txt");
  ASSERT_TRUE(poses.ok()) << poses.status();
  ASSERT_EQ(poses->size(), 1u);
  EXPECT_EQ((*poses)[0].timestamp_ns, 1'305'031'098'665'900'000);
  EXPECT_DOUBLE_EQ((*poses)[0].world_from_camera.translation.z(), 1.6380);
}

TEST(TumTrajectoryTest, BadQuaternionNormNamesLine) {
  const absl::Status status =
      ParseTumTrajectory("# gt\n1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0.5 0.5 0.5 1\n", "groundtruth.txt")
          .status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "groundtruth.txt", 3);
  EXPECT_NE(status.message().find("norm"), std::string_view::npos) << status;
}

TEST(TumTrajectoryTest, BadFieldAndCountAreNamed) {
  absl::Status status = ParseTumTrajectory("1.0 0 0 0 zero 0 0 1\n", "groundtruth.txt").status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "groundtruth.txt", 1);
  EXPECT_NE(status.message().find("field 'qx': 'zero'"), std::string_view::npos) << status;
  status = ParseTumTrajectory("1.0 0 0 0 0 0 1\n", "groundtruth.txt").status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "groundtruth.txt", 1);
  EXPECT_NE(status.message().find("'timestamp tx ty tz qx qy qz qw' (8 fields), found 7"),
            std::string_view::npos)
      << status;
}

TEST(TumScanTest, MissingDepthListIsNotFound) {
  TempDir dir;
  WriteTextFile(dir / "rgb.txt", ListText(2));
  const absl::Status status = ReadTumScan(dir.path()).status();
  ExpectErrorAt(status, absl::StatusCode::kNotFound, "depth.txt", 0);
}

void ExpectSameScan(const RgbdScan& read, const RgbdScan& written) {
  ASSERT_EQ(read.rgb.size(), written.rgb.size());
  for (size_t i = 0; i < read.rgb.size(); ++i) {
    EXPECT_EQ(read.rgb[i].timestamp_ns, written.rgb[i].timestamp_ns);
    EXPECT_EQ(read.rgb[i].path, written.rgb[i].path);
    EXPECT_EQ(read.depth[i].timestamp_ns, written.depth[i].timestamp_ns);
  }
  ASSERT_EQ(read.trajectory.size(), written.trajectory.size());
  for (size_t i = 0; i < read.trajectory.size(); ++i) {
    const TimedPose& a = read.trajectory[i];
    const TimedPose& b = written.trajectory[i];
    EXPECT_EQ(a.timestamp_ns, b.timestamp_ns);
    EXPECT_LT(
        (a.world_from_camera.ToMatrix() - b.world_from_camera.ToMatrix()).cwiseAbs().maxCoeff(),
        1e-9);
  }
  EXPECT_EQ(read.camera.fx, written.camera.fx);
  EXPECT_EQ(read.camera.cy, written.camera.cy);
  EXPECT_EQ(read.depth_scale, written.depth_scale);
}

TEST(TumScanTest, WriteThenReadRoundTrips) {
  TempDir dir;
  const RgbdScan scan = testing::MakeSyntheticScan(40, /*with_hd=*/true);
  ASSERT_TRUE(WriteTumScan(scan, dir.path()).ok());
  absl::StatusOr<RgbdScan> read = ReadTumScan(dir.path());
  ASSERT_TRUE(read.ok()) << read.status();
  ExpectSameScan(*read, scan);
  EXPECT_EQ(read->trajectory_source, "groundtruth.txt");
  EXPECT_FALSE(read->intrinsics_defaulted);
  EXPECT_EQ(read->frames.size(), 40u);  // depth is 3.1 ms after each colour image
  EXPECT_EQ(read->frames[5].depth_offset_ns, 3'100'001);
  ASSERT_TRUE(read->hd.has_value());
  EXPECT_EQ(read->hd->images.size(), 40u);
  EXPECT_EQ(read->hd->images[3].timestamp_ns, scan.hd->images[3].timestamp_ns);
  EXPECT_EQ(read->hd->camera.distortion, scan.hd->camera.distortion);
  EXPECT_LT(RotationDistanceDeg(read->hd->rgb_from_hd, scan.hd->rgb_from_hd), 1e-9);
}

TEST(TumScanTest, WriterSkipsEmptyTrajectoryAndRejectsSpacesInPaths) {
  TempDir dir;
  RgbdScan scan = testing::MakeSyntheticScan(3, /*with_hd=*/false);
  scan.trajectory.clear();
  ASSERT_TRUE(WriteTumScan(scan, dir / "out").ok());
  EXPECT_FALSE(std::filesystem::exists(dir / "out" / "groundtruth.txt"));
  EXPECT_TRUE(std::filesystem::exists(dir / "out" / "camera.json"));
  scan.rgb[1].path = "rgb/with space.png";
  EXPECT_EQ(WriteTumScan(scan, dir / "out").code(), absl::StatusCode::kInvalidArgument);
}

TEST(TumScanTest, ReadsTheFr1XyzLists) {
  A3D_REQUIRE_SHARED_DATA(dir, "rgbd/tum_fr1_xyz_lists");
  absl::StatusOr<RgbdScan> scan = ReadTumScan(dir);
  ASSERT_TRUE(scan.ok()) << scan.status();
  // Counted with grep -cE '^[0-9]' on each file.
  EXPECT_EQ(scan->rgb.size(), 798u);
  EXPECT_EQ(scan->depth.size(), 798u);
  EXPECT_EQ(scan->trajectory.size(), 3000u);
  EXPECT_EQ(scan->trajectory_source, "groundtruth.txt");
  EXPECT_EQ(scan->rgb.front().timestamp_ns, 1'305'031'102'175'304'000);
  EXPECT_EQ(scan->rgb.front().path, "rgb/1305031102.175304.png");
  EXPECT_EQ(scan->depth.back().timestamp_ns, 1'305'031'128'754'646'000);
  // Nearest-within-20-ms pairs every colour image; 789 distinct depth images are used
  // (TUM's associate.py, matching each depth once, finds 792 pairs).
  EXPECT_EQ(scan->frames.size(), 798u);
  const Rigid3d& first = scan->trajectory.front().world_from_camera;
  EXPECT_NEAR(first.translation.x(), 1.3563, 1e-12);
  EXPECT_NEAR(first.rotation.w(),
              -0.3986 / Eigen::Vector4d(0.6132, 0.5962, -0.3311, -0.3986).norm(), 1e-12);
  EXPECT_TRUE(scan->intrinsics_defaulted);
  EXPECT_EQ(scan->camera.fx, 525.0);
  EXPECT_EQ(scan->depth_scale, 5000.0);
}

}  // namespace
}  // namespace a3d

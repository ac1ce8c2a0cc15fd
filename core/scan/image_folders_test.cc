#include "core/scan/image_folders.h"

#include <algorithm>

#include "core/scan/scan_testing.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

using ::a3d::testing::ExpectErrorAt;
using ::a3d::testing::TempDir;
using ::a3d::testing::WriteTextFile;

// Image contents do not matter to the reader; empty files keep the test fast.
void Touch(const std::filesystem::path& path) { WriteTextFile(path, ""); }

TEST(NaturalLessTest, OrdersDigitRunsByValue) {
  std::vector<std::string> names = {"10.png",       "2.png", "1.png",   "frame-003.png",
                                    "frame-02.png", "b.png", "a10.png", "a9.png"};
  std::sort(names.begin(), names.end(), NaturalLess);
  EXPECT_EQ(names, (std::vector<std::string>{"1.png", "2.png", "10.png", "a9.png", "a10.png",
                                             "b.png", "frame-02.png", "frame-003.png"}));
  EXPECT_FALSE(NaturalLess("007", "007"));
  EXPECT_NE(NaturalLess("007", "7"), NaturalLess("7", "007"));  // strict weak order
}

TEST(SynthesizedTimestampTest, IsThirtyHertzWithoutDrift) {
  EXPECT_EQ(SynthesizedTimestampNs(0), 0);
  EXPECT_EQ(SynthesizedTimestampNs(1), 33'333'333);
  EXPECT_EQ(SynthesizedTimestampNs(30), 1'000'000'000);
  EXPECT_EQ(SynthesizedTimestampNs(30'000), 1'000'000'000'000);
}

TEST(ImageFolderScanTest, PairsByStemAndCountsUnpaired) {
  TempDir dir;
  for (const char* stem : {"1", "2", "10"}) Touch(dir / "color" / (std::string(stem) + ".png"));
  for (const char* stem : {"1", "10", "11"}) Touch(dir / "depth" / (std::string(stem) + ".png"));
  Touch(dir / "color" / "notes.txt");  // ignored
  absl::StatusOr<RgbdScan> scan = ReadImageFolderScan(dir.path());
  ASSERT_TRUE(scan.ok()) << scan.status();
  EXPECT_EQ(scan->layout, ScanLayout::kImageFolders);
  EXPECT_TRUE(scan->timestamps_synthesized);
  ASSERT_EQ(scan->rgb.size(), 3u);
  ASSERT_EQ(scan->depth.size(), 3u);
  ASSERT_EQ(scan->frames.size(), 2u);
  EXPECT_EQ(scan->frames[0].rgb_path, "color/1.png");
  EXPECT_EQ(scan->frames[0].depth_path, "depth/1.png");
  EXPECT_EQ(scan->frames[1].rgb_path, "color/10.png");
  EXPECT_EQ(scan->frames[1].depth_path, "depth/10.png");
  EXPECT_EQ(scan->frames[1].timestamp_ns, SynthesizedTimestampNs(2));  // stems 1, 2, 10, 11
  EXPECT_EQ(scan->depth.back().timestamp_ns, SynthesizedTimestampNs(3));
  EXPECT_TRUE(scan->trajectory.empty());
  EXPECT_TRUE(scan->intrinsics_defaulted);
  EXPECT_EQ(scan->depth_scale, 1000.0);
}

TEST(ImageFolderScanTest, DuplicateStemsAreAnError) {
  TempDir dir;
  Touch(dir / "image" / "0.jpg");
  Touch(dir / "image" / "0.png");
  Touch(dir / "depth" / "0.png");
  ExpectErrorAt(ReadImageFolderScan(dir.path()).status(), absl::StatusCode::kInvalidArgument,
                "image", 0);
}

TEST(ImageFolderScanTest, CameraJsonOverridesIclDefaults) {
  TempDir dir;
  Touch(dir / "color" / "1.png");
  Touch(dir / "depth" / "1.png");
  WriteTextFile(dir / "pose.txt", "0.1 0.2 0.3 0 0 0 1\n");
  absl::StatusOr<RgbdScan> scan = ReadImageFolderScan(dir.path());
  ASSERT_TRUE(scan.ok()) << scan.status();
  EXPECT_EQ(scan->camera.fy, -480.0);
  EXPECT_EQ(scan->depth_scale, 5000.0);
  WriteTextFile(
      dir / "camera.json",
      R"({"width": 320, "height": 240, "fx": 240.6, "fy": 240, "cx": 159.5, "cy": 119.5})");
  scan = ReadImageFolderScan(dir.path());
  ASSERT_TRUE(scan.ok()) << scan.status();
  EXPECT_EQ(scan->camera.width, 320);
  EXPECT_EQ(scan->camera.fy, 240.0);
  EXPECT_EQ(scan->depth_scale, 5000.0);  // camera.json has none: the ICL default stays
  EXPECT_FALSE(scan->intrinsics_defaulted);
}

TEST(ImageFolderScanTest, BadPoseLineNamesFileAndLine) {
  A3D_REQUIRE_SHARED_DATA(source, "rgbd/icl_5frames_gt");
  TempDir dir;
  testing::CopyTree(source, dir / "icl");
  WriteTextFile(dir / "icl" / "pose.txt",
                "0 0 0 0 0 0 1\n0 0 0 0 0 0 1\n0 0 0 0 0 1\n0 0 0 0 0 0 1\n0 0 0 0 0 0 1\n");
  const absl::Status status = ReadImageFolderScan(dir / "icl").status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "pose.txt", 3);
  EXPECT_NE(status.message().find("expected 'tx ty tz qx qy qz qw' (7 fields), found 6"),
            std::string_view::npos)
      << status;
}

TEST(ImageFolderScanTest, ReadsLivingRoomMicro) {
  A3D_REQUIRE_SHARED_DATA(dir, "rgbd/livingroom1_micro");
  absl::StatusOr<RgbdScan> scan = ReadImageFolderScan(dir);
  ASSERT_TRUE(scan.ok()) << scan.status();
  EXPECT_EQ(scan->rgb.size(), 211u);
  EXPECT_EQ(scan->depth.size(), 211u);
  ASSERT_EQ(scan->frames.size(), 211u);
  EXPECT_EQ(scan->frames[0].rgb_path, "image/00000.jpg");
  EXPECT_EQ(scan->frames[210].depth_path, "depth/00210.png");
  EXPECT_EQ(scan->frames[1].timestamp_ns, 33'333'333);
  EXPECT_EQ(scan->trajectory_source, "open3d_trajectory.log");
  ASSERT_EQ(scan->trajectory.size(), 211u);
  EXPECT_LT((scan->trajectory[0].world_from_camera.ToMatrix() - Eigen::Matrix4d::Identity())
                .cwiseAbs()
                .maxCoeff(),
            1e-12);
  EXPECT_EQ(scan->trajectory[210].timestamp_ns, scan->frames[210].timestamp_ns);
  EXPECT_EQ(scan->depth_scale, 1000.0);  // 16-bit millimetres
  EXPECT_TRUE(scan->intrinsics_defaulted);
  EXPECT_EQ(scan->camera.fx, 525.0);
  EXPECT_EQ(scan->camera.cx, 319.5);
}

TEST(ImageFolderScanTest, ReadsIclFiveFrames) {
  A3D_REQUIRE_SHARED_DATA(dir, "rgbd/icl_5frames_gt");
  absl::StatusOr<RgbdScan> scan = ReadImageFolderScan(dir);
  ASSERT_TRUE(scan.ok()) << scan.status();
  ASSERT_EQ(scan->frames.size(), 5u);
  EXPECT_EQ(scan->frames[4].rgb_path, "color/5.png");
  EXPECT_EQ(scan->trajectory_source, "pose.txt");
  ASSERT_EQ(scan->trajectory.size(), 5u);
  // pose.txt line 1: 0.000466347 0.00895357 -2.24935 -0.00101358 0.00052453 -0.000231475 0.999999
  const Rigid3d& first = scan->trajectory[0].world_from_camera;
  EXPECT_EQ(first.translation, Eigen::Vector3d(0.000466347, 0.00895357, -2.24935));
  EXPECT_NEAR(first.rotation.x(), -0.00101358, 1e-6);
  EXPECT_NEAR(first.rotation.w(), 0.999999, 1e-6);
  EXPECT_EQ(scan->camera.fx, 481.2);
  EXPECT_EQ(scan->camera.fy, -480.0);
  EXPECT_EQ(scan->depth_scale, 5000.0);
  EXPECT_TRUE(scan->intrinsics_defaulted);
}

}  // namespace
}  // namespace a3d

#include "core/scan/scan_reader.h"

#include "core/scan/scan_testing.h"
#include "core/scan/tum_format.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

using ::a3d::testing::ExpectErrorAt;
using ::a3d::testing::TempDir;
using ::a3d::testing::WriteTextFile;

ScanReadOptions CountMissingImages() {
  ScanReadOptions options;
  options.require_image_files = false;
  return options;
}

TEST(DetectScanLayoutTest, NamesWhatItLookedFor) {
  TempDir dir;
  WriteTextFile(dir / "notes.txt", "hello");
  const absl::Status status = DetectScanLayout(dir.path()).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kNotFound);
  for (const char* expected : {"rgb.txt + depth.txt", "depth/", "image/, color/, rgb/"}) {
    EXPECT_NE(status.message().find(expected), std::string_view::npos) << status;
  }
  EXPECT_EQ(DetectScanLayout(dir / "absent").status().code(), absl::StatusCode::kNotFound);
}

TEST(DetectScanLayoutTest, TumListsWinOverImageFolders) {
  TempDir dir;
  std::filesystem::create_directories(dir / "rgb");
  std::filesystem::create_directories(dir / "depth");
  EXPECT_EQ(DetectScanLayout(dir.path()).value(), ScanLayout::kImageFolders);
  WriteTextFile(dir / "depth.txt", "# only depth\n");
  EXPECT_EQ(DetectScanLayout(dir.path()).value(), ScanLayout::kTum);
  // rgb.txt is then reported missing by name.
  ExpectErrorAt(ReadScan(dir.path()).status(), absl::StatusCode::kNotFound, "rgb.txt", 0);
}

TEST(ScanReadOptionsTest, RejectsNegativeTolerance) {
  ScanReadOptions options;
  options.max_association_difference_ns = -1;
  EXPECT_EQ(options.Validate().code(), absl::StatusCode::kInvalidArgument);
  TempDir dir;
  EXPECT_EQ(ReadScan(dir.path(), options).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ReadScanTest, ToleranceChangesAssociation) {
  TempDir dir;
  ASSERT_TRUE(WriteTumScan(testing::MakeSyntheticScan(10, false), dir.path()).ok());
  ScanReadOptions options = CountMissingImages();
  options.max_association_difference_ns = 3'100'000;  // depth is 3.100001 ms late
  absl::StatusOr<RgbdScan> scan = ReadScan(dir.path(), options);
  ASSERT_TRUE(scan.ok()) << scan.status();
  EXPECT_TRUE(scan->frames.empty());
  options.max_association_difference_ns = 3'100'001;
  EXPECT_EQ(ReadScan(dir.path(), options)->frames.size(), 10u);
}

TEST(ReadScanTest, PresentImagesAreCounted) {
  TempDir dir;
  const RgbdScan written = testing::MakeSyntheticScan(4, false);
  ASSERT_TRUE(WriteTumScan(written, dir.path()).ok());
  WriteTextFile(dir / written.rgb[0].path, "");
  WriteTextFile(dir / written.rgb[2].path, "");
  absl::StatusOr<RgbdScan> scan = ReadScan(dir.path(), CountMissingImages());
  ASSERT_TRUE(scan.ok()) << scan.status();
  EXPECT_TRUE(scan->image_files.checked);
  EXPECT_EQ(scan->image_files.rgb.listed, 4);
  EXPECT_EQ(scan->image_files.rgb.present, 2);
  EXPECT_EQ(scan->image_files.rgb.first_missing, written.rgb[1].path);
  EXPECT_EQ(scan->image_files.depth.present, 0);
}

TEST(ReadScanTest, Fr1XyzListsWithoutImages) {
  A3D_REQUIRE_SHARED_DATA(dir, "rgbd/tum_fr1_xyz_lists");
  // Required by default: the missing images are an error that says how to read anyway.
  const absl::Status status = ReadScan(dir).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kNotFound);
  EXPECT_NE(status.message().find("798 of 798 listed colour files are missing"),
            std::string_view::npos)
      << status;
  EXPECT_NE(status.message().find("require_image_files"), std::string_view::npos) << status;

  absl::StatusOr<RgbdScan> scan = ReadScan(dir, CountMissingImages());
  ASSERT_TRUE(scan.ok()) << scan.status();
  EXPECT_EQ(scan->layout, ScanLayout::kTum);
  EXPECT_EQ(scan->image_files.rgb.listed, 798);
  EXPECT_EQ(scan->image_files.rgb.present, 0);
  EXPECT_EQ(scan->image_files.depth.listed, 798);
  EXPECT_EQ(scan->image_files.depth.present, 0);

  ScanReadOptions unchecked;
  unchecked.check_image_files = false;
  scan = ReadScan(dir, unchecked);
  ASSERT_TRUE(scan.ok()) << scan.status();
  EXPECT_FALSE(scan->image_files.checked);
}

TEST(ReadScanTest, CorruptedCopiesOfFr1XyzNameFileAndLine) {
  A3D_REQUIRE_SHARED_DATA(source, "rgbd/tum_fr1_xyz_lists");
  const ScanReadOptions options = CountMissingImages();
  struct Corruption {
    std::string file;
    int line;
    std::string text;
    std::string expected;
  };
  const std::vector<Corruption> corruptions = {
      {"rgb.txt", 7, "1305031102.275326", "expected 'timestamp filename' (2 fields), found 1"},
      {"rgb.txt", 9, "1305031102.3x rgb/x.png", "timestamp '1305031102.3x' is not a number"},
      {"depth.txt", 12, "1305031102.2 depth/x.png",
       "timestamp 1305031102.2 is not after the previous 1305031102.394772 (line 11)"},
      {"groundtruth.txt", 20, "1305031098.8258 1.3208 0.6289 1.6008 0.6149 0.6046 -0.3265 0.3",
       "quaternion (qx qy qz qw) has norm"},
      {"groundtruth.txt", 21, "1305031098.9 1.3 0.6 1.6 0.6 0.6 -0.3", "(8 fields), found 7"},
  };
  for (const Corruption& corruption : corruptions) {
    SCOPED_TRACE(corruption.file + ":" + std::to_string(corruption.line));
    TempDir dir;
    testing::CopyTree(source, dir / "scan");
    const std::filesystem::path file = dir / "scan" / corruption.file;
    WriteTextFile(
        file, testing::ReplaceLine(testing::ReadTextFile(file), corruption.line, corruption.text));
    const absl::Status status = ReadScan(dir / "scan", options).status();
    ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, corruption.file, corruption.line);
    EXPECT_NE(std::string(status.message()).find(corruption.expected), std::string::npos) << status;
  }
}

TEST(ReadScanTest, TruncatedTrajectoryLogOfLivingRoom) {
  A3D_REQUIRE_SHARED_DATA(source, "rgbd/livingroom1_micro");
  TempDir dir;
  // Only the trajectory is copied; empty stand-in images keep the test fast.
  std::string log = testing::ReadTextFile(source / "open3d_trajectory.log");
  log.resize(log.rfind("0.40993299"));  // cut inside the last matrix, after its 2nd row
  WriteTextFile(dir / "open3d_trajectory.log", log);
  WriteTextFile(dir / "image" / "00000.jpg", "");
  WriteTextFile(dir / "depth" / "00000.png", "");
  const absl::Status status = ReadScan(dir.path()).status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "open3d_trajectory.log", 1053);
  EXPECT_NE(std::string(status.message())
                .find("frame 210: incomplete matrix, the file ends after 2 of 4 rows"),
            std::string::npos)
      << status;
}

TEST(ReadScanTest, DetectsBothImageFolderSamples) {
  A3D_REQUIRE_SHARED_DATA(livingroom, "rgbd/livingroom1_micro");
  A3D_REQUIRE_SHARED_DATA(icl, "rgbd/icl_5frames_gt");
  absl::StatusOr<RgbdScan> scan = ReadScan(livingroom);
  ASSERT_TRUE(scan.ok()) << scan.status();
  EXPECT_EQ(scan->layout, ScanLayout::kImageFolders);
  EXPECT_EQ(scan->frames.size(), 211u);
  EXPECT_EQ(scan->image_files.rgb.present, 211);
  scan = ReadScan(icl);
  ASSERT_TRUE(scan.ok()) << scan.status();
  EXPECT_EQ(scan->frames.size(), 5u);
  EXPECT_EQ(scan->trajectory.size(), 5u);
}

}  // namespace
}  // namespace a3d

#include "core/scan/scan_summary.h"

#include "core/scan/scan_reader.h"
#include "core/scan/scan_testing.h"
#include "core/scan/tum_format.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

using ::a3d::testing::ExpectErrorAt;
using ::a3d::testing::TempDir;

constexpr int64_t kMs = 1'000'000;

bool HasWarningContaining(const ScanSummary& summary, std::string_view text) {
  for (const std::string& warning : summary.warnings) {
    if (warning.find(text) != std::string::npos) return true;
  }
  return false;
}

// A TUM scan of `count` frames with real (tiny) images written into `dir`.
RgbdScan WriteSmallScanWithImages(const std::filesystem::path& dir, int count) {
  RgbdScan scan = testing::MakeSyntheticScan(count, false);
  scan.camera = Camera::Pinhole(8, 6, 5, 5, 3.5, 2.5);
  EXPECT_TRUE(WriteTumScan(scan, dir).ok());
  for (int i = 0; i < count; ++i) {
    testing::WriteColourPng(dir / scan.rgb[i].path, 8, 6);
    testing::WriteDepthPng(dir / scan.depth[i].path, 8, 6, 10000, /*zero_pixels=*/12);
  }
  return scan;
}

TEST(SummarizeTimestampsTest, RateDurationAndGaps) {
  std::vector<int64_t> t_ns;
  for (int i = 0; i < 10; ++i) t_ns.push_back(i * 10 * kMs);
  t_ns.push_back(t_ns.back() + 30 * kMs);   // 3x median: a gap
  t_ns.push_back(t_ns.back() + 25 * kMs);   // exactly 2.5x: not a gap
  t_ns.push_back(t_ns.back() + 100 * kMs);  // the longest gap
  const StreamSummary summary = SummarizeTimestamps(t_ns);
  EXPECT_EQ(summary.count, 13);
  EXPECT_DOUBLE_EQ(summary.rate_hz, 100.0);
  EXPECT_DOUBLE_EQ(summary.duration_s, 0.245);
  EXPECT_EQ(summary.gap_count, 2);
  EXPECT_DOUBLE_EQ(summary.longest_gap_s, 0.1);
  EXPECT_EQ(SummarizeTimestamps({5}).rate_hz, 0.0);
}

TEST(SummarizeScanTest, ReadsImageFormatAndDepthRange) {
  TempDir dir;
  WriteSmallScanWithImages(dir.path(), 3);
  absl::StatusOr<RgbdScan> scan = ReadScan(dir.path());
  ASSERT_TRUE(scan.ok()) << scan.status();
  absl::StatusOr<ScanSummary> summary = SummarizeScan(*scan);
  ASSERT_TRUE(summary.ok()) << summary.status();
  ASSERT_TRUE(summary->rgb_image.has_value());
  EXPECT_EQ(summary->rgb_image->width, 8);
  EXPECT_EQ(summary->rgb_image->channels, 3);
  EXPECT_EQ(summary->rgb_image->bits_per_channel, 8);
  ASSERT_TRUE(summary->depth_image.has_value());
  EXPECT_EQ(summary->depth_image->bits_per_channel, 16);
  ASSERT_TRUE(summary->depth_range.has_value());
  EXPECT_DOUBLE_EQ(summary->depth_range->median_m, 2.0);           // 10000 / 5000
  EXPECT_DOUBLE_EQ(summary->depth_range->invalid_fraction, 0.25);  // 12 of 48 pixels
  EXPECT_EQ(summary->frame_count, 3);
  EXPECT_TRUE(summary->warnings.empty()) << summary->warnings.front();
}

TEST(SummarizeScanTest, EightBitDepthIsAnErrorNamingTheFile) {
  TempDir dir;
  const RgbdScan written = WriteSmallScanWithImages(dir.path(), 2);
  testing::WriteGrey8Png(dir / written.depth[0].path, 8, 6);
  absl::StatusOr<RgbdScan> scan = ReadScan(dir.path());
  ASSERT_TRUE(scan.ok()) << scan.status();
  const absl::Status status = SummarizeScan(*scan).status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, written.depth[0].path, 0);
  EXPECT_NE(status.message().find("must be 16-bit single-channel, found 8-bit 1-channel"),
            std::string_view::npos)
      << status;
}

TEST(SummarizeScanTest, UndecodableImageIsDataLoss) {
  TempDir dir;
  const RgbdScan written = WriteSmallScanWithImages(dir.path(), 2);
  testing::WriteTextFile(dir / written.rgb[0].path, "not a png");
  absl::StatusOr<RgbdScan> scan = ReadScan(dir.path());
  ASSERT_TRUE(scan.ok()) << scan.status();
  ExpectErrorAt(SummarizeScan(*scan).status(), absl::StatusCode::kDataLoss, written.rgb[0].path, 0);
}

TEST(ProbeEncodedImageTest, SizeOfAPngAndDataLossForOtherBytes) {
  TempDir dir;
  testing::WriteColourPng(dir / "front.png", 8, 6);
  const absl::StatusOr<ImageInfo> info = ProbeEncodedImage(testing::ReadTextFile(dir / "front.png"), "front.png");
  ASSERT_TRUE(info.ok()) << info.status();
  EXPECT_EQ(info->width, 8);
  EXPECT_EQ(info->height, 6);
  EXPECT_EQ(info->channels, 3);
  const absl::Status text = ProbeEncodedImage("not an image", "side.png").status();
  EXPECT_EQ(text.code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(text.message().find("side.png"), std::string::npos) << text;
  EXPECT_EQ(ProbeEncodedImage("", "empty.png").status().code(), absl::StatusCode::kDataLoss);
}

TEST(SummarizeScanTest, HdStreamIsSummarised) {
  TempDir dir;
  ASSERT_TRUE(WriteTumScan(testing::MakeSyntheticScan(24, true), dir.path()).ok());
  ScanReadOptions options;
  options.require_image_files = false;
  absl::StatusOr<RgbdScan> scan = ReadScan(dir.path(), options);
  ASSERT_TRUE(scan.ok()) << scan.status();
  absl::StatusOr<ScanSummary> summary = SummarizeScan(*scan);
  ASSERT_TRUE(summary.ok()) << summary.status();
  ASSERT_TRUE(summary->hd.has_value());
  EXPECT_EQ(summary->hd->images.count, 24);
  EXPECT_NEAR(summary->hd->images.rate_hz, 24.0, 1e-6);
  EXPECT_NEAR(summary->hd->baseline_m, scan->hd->rgb_from_hd.translation.norm(), 1e-12);
  EXPECT_TRUE(HasWarningContaining(*summary, "24 HD colour files listed, 0 present"));
  const nlohmann::json json = ScanSummaryToJson(*summary);
  EXPECT_EQ(json["hd"]["images"]["count"], 24);
  EXPECT_EQ(json["hd"]["camera"]["model"], "opencv");
  EXPECT_NE(FormatScanSummaryText(*summary).find("hd camera     opencv 1920x1080"),
            std::string::npos);
}

TEST(SummarizeScanTest, Fr1XyzLists) {
  A3D_REQUIRE_SHARED_DATA(dir, "rgbd/tum_fr1_xyz_lists");
  ScanReadOptions options;
  options.require_image_files = false;
  absl::StatusOr<RgbdScan> scan = ReadScan(dir, options);
  ASSERT_TRUE(scan.ok()) << scan.status();
  absl::StatusOr<ScanSummary> summary = SummarizeScan(*scan);
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_EQ(summary->rgb.count, 798);
  EXPECT_EQ(summary->depth.count, 798);
  EXPECT_EQ(summary->frame_count, 798);
  EXPECT_EQ(summary->unmatched_rgb, 0);
  EXPECT_EQ(summary->unmatched_depth, 9);          // 789 distinct depth images are used
  EXPECT_NEAR(summary->rgb.rate_hz, 31.15, 0.01);  // median interval 32.107 ms
  EXPECT_NEAR(summary->depth.rate_hz, 30.74, 0.01);
  EXPECT_NEAR(summary->rgb.duration_s, 26.572059, 1e-9);
  EXPECT_EQ(summary->rgb.gap_count, 0);
  EXPECT_EQ(summary->trajectory.count, 3000);
  EXPECT_NEAR(summary->trajectory.rate_hz, 100.0, 1e-9);
  EXPECT_EQ(summary->trajectory.gap_count, 1);
  EXPECT_NEAR(summary->trajectory.longest_gap_s, 0.1101, 1e-9);
  EXPECT_NEAR(summary->path_length_m, 9.159268, 1e-5);
  EXPECT_LE(summary->max_abs_depth_offset_s, 0.02);
  EXPECT_FALSE(summary->rgb_image.has_value());
  EXPECT_FALSE(summary->depth_range.has_value());
  EXPECT_TRUE(summary->intrinsics_defaulted);
  EXPECT_TRUE(HasWarningContaining(*summary, "798 colour files listed, 0 present"));
  EXPECT_TRUE(HasWarningContaining(*summary, "798 depth files listed, 0 present"));
  EXPECT_TRUE(HasWarningContaining(*summary, "no camera.json: intrinsics are the Kinect default"));

  const nlohmann::json json = ScanSummaryToJson(*summary);
  EXPECT_EQ(json["layout"], "tum");
  EXPECT_EQ(json["colour"]["files"]["present"], 0);
  EXPECT_EQ(json["trajectory"]["count"], 3000);
  EXPECT_EQ(json["intrinsics"]["defaulted"], true);
  const std::string text = FormatScanSummaryText(*summary);
  EXPECT_NE(text.find("colour        798 listed, 0 present; 31.15 Hz"), std::string::npos) << text;
  EXPECT_NE(text.find("warning       798 colour files listed, 0 present"), std::string::npos)
      << text;
}

TEST(SummarizeScanTest, LivingRoomMicro) {
  A3D_REQUIRE_SHARED_DATA(dir, "rgbd/livingroom1_micro");
  absl::StatusOr<RgbdScan> scan = ReadScan(dir);
  ASSERT_TRUE(scan.ok()) << scan.status();
  absl::StatusOr<ScanSummary> summary = SummarizeScan(*scan);
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_EQ(summary->frame_count, 211);
  EXPECT_NEAR(summary->rgb.rate_hz, 30.0, 0.01);
  EXPECT_TRUE(summary->timestamps_synthesized);
  ASSERT_TRUE(summary->rgb_image.has_value());
  EXPECT_EQ(summary->rgb_image->width, 640);
  EXPECT_EQ(summary->rgb_image->height, 480);
  EXPECT_EQ(summary->rgb_image->channels, 3);
  ASSERT_TRUE(summary->depth_image.has_value());
  EXPECT_EQ(summary->depth_image->width, 640);
  EXPECT_EQ(summary->depth_image->bits_per_channel, 16);
  ASSERT_TRUE(summary->depth_range.has_value());
  // Millimetre depth of a synthetic living room: metres-scale values, not 1000x off.
  EXPECT_GT(summary->depth_range->min_m, 0.1);
  EXPECT_GT(summary->depth_range->median_m, 0.5);
  EXPECT_LT(summary->depth_range->max_m, 10.0);
  EXPECT_EQ(summary->trajectory.count, 211);
  EXPECT_NEAR(summary->path_length_m, 3.708004, 1e-5);
  EXPECT_TRUE(HasWarningContaining(*summary, "synthesised at 30 Hz"));
  EXPECT_FALSE(HasWarningContaining(*summary, "files listed"));
}

TEST(SummarizeScanTest, IclFiveFrames) {
  A3D_REQUIRE_SHARED_DATA(dir, "rgbd/icl_5frames_gt");
  absl::StatusOr<RgbdScan> scan = ReadScan(dir);
  ASSERT_TRUE(scan.ok()) << scan.status();
  absl::StatusOr<ScanSummary> summary = SummarizeScan(*scan);
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_EQ(summary->frame_count, 5);
  EXPECT_EQ(summary->trajectory.count, 5);
  EXPECT_EQ(summary->depth_image->height, 480);
  EXPECT_GT(summary->depth_range->median_m, 0.3);
  EXPECT_LT(summary->depth_range->max_m, 20.0);
}

}  // namespace
}  // namespace a3d

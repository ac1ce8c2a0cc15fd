#include "core/capture/video_probe.h"

#include <fstream>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

using ::testing::HasSubstr;

// Writes a short MPEG-4 clip with moving content (so frames are not all skipped).
void WriteClip(const std::filesystem::path& path, int frames) {
  cv::VideoWriter writer(path.string(), cv::VideoWriter::fourcc('m', 'p', '4', 'v'), 25.0, cv::Size(320, 240));
  ASSERT_TRUE(writer.isOpened());
  for (int i = 0; i < frames; ++i) {
    cv::Mat frame(240, 320, CV_8UC3, cv::Scalar(40, 80, 120));
    cv::circle(frame, cv::Point(20 + 5 * i, 120), 15, cv::Scalar(255, 255, 255), -1);
    writer.write(frame);
  }
}

TEST(VideoProbe, ReportsSizeRateAndExactFrameCount) {
  testing::TempDir dir;
  WriteClip(dir / "clip.mp4", 40);
  const auto quick = ProbeVideo(dir / "clip.mp4");
  ASSERT_TRUE(quick.ok()) << quick.status();
  EXPECT_EQ(quick->width, 320);
  EXPECT_EQ(quick->height, 240);
  EXPECT_NEAR(quick->fps, 25.0, 1e-6);
  EXPECT_EQ(quick->frame_count, 40);
  const auto full = ProbeVideo(dir / "clip.mp4", {.decode_all_frames = true});
  ASSERT_TRUE(full.ok()) << full.status();
  EXPECT_TRUE(full->decoded_all_frames);
  EXPECT_EQ(full->frame_count, 40);
  ASSERT_EQ(full->frame_times_ms.size(), 40u);
}

TEST(VideoProbe, TruncatedAndBogusFilesAreDataLoss) {
  testing::TempDir dir;
  WriteClip(dir / "clip.mp4", 40);
  const std::string bytes = testing::ReadTextFile(dir / "clip.mp4");
  testing::WriteTextFile(dir / "cut.mp4", bytes.substr(0, bytes.size() * 6 / 10));
  const auto cut = ProbeVideo(dir / "cut.mp4");
  EXPECT_EQ(cut.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(cut.status().message()), HasSubstr("cut.mp4"));
  testing::WriteTextFile(dir / "text.mp4", "this is not a video");
  EXPECT_EQ(ProbeVideo(dir / "text.mp4").status().code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(ProbeVideo(dir / "absent.mp4").status().code(), absl::StatusCode::kNotFound);
}

TEST(VideoProbe, RealSampleFromSharedData) {
  A3D_REQUIRE_SHARED_DATA(video, "etg/tobii_g2_mobilegazemapping/worldCamera.mp4");
  const auto info = ProbeVideo(video, {.decode_all_frames = true});
  ASSERT_TRUE(info.ok()) << info.status();
  EXPECT_EQ(info->width, 1920);
  EXPECT_EQ(info->height, 1080);
  EXPECT_EQ(info->frame_count, 50);
  EXPECT_NEAR(info->fps, 25.0, 1e-6);
}

}  // namespace
}  // namespace a3d

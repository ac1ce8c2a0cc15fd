#include "core/capture/recording_summary.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace a3d {
namespace {

using ::testing::HasSubstr;

TEST(RecordingSummary, CountsRatesGapsAndWarnings) {
  Recording recording;
  recording.source_format = "test";
  recording.scene_video.width = 640;  // size known, intrinsics not
  recording.scene_video.height = 480;
  // 100 Hz gaze for 1 s with a 100 ms dropout, every 10th sample invalid, one off-image.
  for (int i = 0; i <= 100; ++i) {
    if (i > 40 && i < 50) continue;
    GazeSample s;
    s.timestamp_ns = int64_t{10'000'000} * i;
    s.valid = i % 10 != 0;
    if (s.valid) s.gaze_px = i == 33 ? Eigen::Vector2d(900, 10) : Eigen::Vector2d(320, 240);
    recording.gaze.push_back(s);
  }
  for (int i = 0; i < 30; ++i) recording.scene_video.frame_timestamps_ns.push_back(int64_t{33'333'333} * i);
  recording.events.push_back({"blink", 0, 1, ""});
  recording.events.push_back({"blink", 5, 6, ""});
  const RecordingSummary summary = SummarizeRecording(recording, std::nullopt);
  EXPECT_EQ(summary.gaze.timing.count, 92);
  EXPECT_EQ(summary.gaze.invalid, 11);  // i = 0, 10, ..., 100; none falls in the dropout
  EXPECT_EQ(summary.gaze.valid, 81);
  EXPECT_EQ(summary.gaze.outside_image, 1);
  EXPECT_NEAR(summary.gaze.timing.rate_hz, 100.0, 1e-6);
  EXPECT_EQ(summary.gaze.timing.gaps, 1);
  EXPECT_NEAR(summary.gaze.timing.longest_gap_s, 0.1, 1e-9);
  EXPECT_NEAR(summary.duration_s, 1.0, 1e-9);
  EXPECT_NEAR(summary.scene_frames.rate_hz, 30.0, 1e-3);
  EXPECT_EQ(summary.event_counts.at("blink"), 2);
  EXPECT_THAT(summary.warnings, ::testing::Contains(HasSubstr("no scene video file")));
  const nlohmann::json j = RecordingSummaryToJson(summary);
  EXPECT_EQ(j["gaze"]["valid"], 81);
  EXPECT_EQ(j["scene_size"][0], 640);
  EXPECT_TRUE(j["scene_camera"].is_null());
  EXPECT_THAT(summary.warnings, ::testing::Contains(HasSubstr("no scene camera calibration")));
  const std::string text = FormatRecordingSummaryText(summary);
  EXPECT_THAT(text, HasSubstr("81 valid, 11 invalid"));
  EXPECT_THAT(text, HasSubstr("100.00 Hz"));
}

}  // namespace
}  // namespace a3d

#include "workers/workers_testing.h"

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "core/capture/recording_io.h"
#include "core/scan/scan_testing.h"
#include "core/scan/tum_format.h"
#include "gtest/gtest.h"

namespace a3d::testing {
namespace fs = std::filesystem;

namespace {

constexpr int kWidth = 160, kHeight = 120;
constexpr int64_t kStartNs = 5'000'000'000;

void WriteClip(const fs::path& path, int frames) {
  cv::VideoWriter writer(path.string(), cv::VideoWriter::fourcc('m', 'p', '4', 'v'), 12.0, cv::Size(kWidth, kHeight));
  ASSERT_TRUE(writer.isOpened()) << path;
  for (int i = 0; i < frames; ++i) {
    cv::Mat frame(kHeight, kWidth, CV_8UC3, cv::Scalar(40, 80, 120));
    cv::circle(frame, cv::Point(10 + 5 * i % kWidth, 60), 8, cv::Scalar(255, 255, 255), -1);
    writer.write(frame);
  }
}

}  // namespace

void WriteTinyRecording(const fs::path& dir, const TinyRecordingOptions& options) {
  Recording recording;
  recording.source_format = "test";
  recording.device = "tiny test glasses";
  recording.scene_camera = Camera::Pinhole(kWidth, kHeight, 100, 100, 79.5, 59.5);
  recording.scene_video.width = kWidth;
  recording.scene_video.height = kHeight;
  const int timestamps = options.frame_timestamps < 0 ? options.frames : options.frame_timestamps;
  for (int i = 0; i < timestamps; ++i) {
    recording.scene_video.frame_timestamps_ns.push_back(kStartNs + int64_t{83'333'333} * i);
  }
  const int gaze_samples = std::max(1, options.frames * 30 / 12);
  for (int i = 0; i < gaze_samples; ++i) {
    GazeSample sample;
    sample.timestamp_ns = kStartNs + int64_t{33'333'333} * i;
    sample.valid = !options.all_gaze_invalid && i % 10 != 9;
    if (sample.valid) sample.gaze_px = {20.0 + (i * 3) % 120, 30.0 + (i * 2) % 60};
    recording.gaze.push_back(sample);
  }
  fs::path clip;
  if (options.with_video) {
    clip = dir.parent_path() / (dir.filename().string() + "_clip.mp4");
    WriteClip(clip, options.frames);
    recording.scene_video.video_path = clip;
  }
  const absl::Status status = WriteNeutralRecording(recording, dir);
  ASSERT_TRUE(status.ok()) << status;
  if (!clip.empty()) fs::remove(clip);
}

void WriteTinyScan(const fs::path& dir, int frames) {
  RgbdScan scan = MakeSyntheticScan(frames, /*with_hd=*/false);
  scan.camera = Camera::Pinhole(80, 60, 70, 70, 39.5, 29.5);
  scan.root = dir;
  fs::create_directories(dir);
  for (const TimedFile& file : scan.rgb) WriteColourPng(dir / file.path, 80, 60);
  for (const TimedFile& file : scan.depth) WriteDepthPng(dir / file.path, 80, 60, 5000, 10);
  const absl::Status status = WriteTumScan(scan, dir);
  ASSERT_TRUE(status.ok()) << status;
}

}  // namespace a3d::testing

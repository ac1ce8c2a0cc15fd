#include "client/capture/capture_test_data.h"

#include <cmath>
#include <fstream>
#include <random>
#include <sstream>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "core/capture/recording_io.h"
#include "core/scan/camera_json.h"
#include "core/scan/scan_reader.h"
#include "core/scan/tum_format.h"
#include "gtest/gtest.h"
#include "server/capture/capture_assembler.h"
#include "tests/support/test_support.h"

namespace a3d::testing {
namespace fs = std::filesystem;
namespace {

constexpr int64_t kStartNs = 1'305'031'102'175'304'123;  // ns digits on purpose
constexpr int kWidth = 32, kHeight = 24;

void WriteImage(const fs::path& path, const cv::Mat& image) {
  fs::create_directories(path.parent_path());
  ASSERT_TRUE(cv::imwrite(path.string(), image)) << path;
}

cv::Mat Noise(int type, uint32_t seed) {
  cv::Mat image(kHeight, kWidth, type);
  cv::RNG rng(seed);
  rng.fill(image, cv::RNG::UNIFORM, 0, type == CV_16UC1 ? 20000 : 255);
  return image;
}

Rigid3d Pose(int k) {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.01 * k, Eigen::Vector3d::UnitZ())),
                 Eigen::Vector3d(0.1 * k, 0.02, 1.5));
}

EyeSample Eye(int i, bool valid) {
  EyeSample eye;
  eye.valid = valid;
  if (valid) {
    eye.gaze_px = Eigen::Vector2d(600.125 + i * 0.3, 400.0 - i * 0.1);
    eye.pupil_diameter_mm = 3.0 + 0.001 * i;
    eye.gaze_origin_mm = Eigen::Vector3d(-30.5, 10.25, -20.0 + 0.01 * i);
    eye.gaze_direction = Eigen::Vector3d(0.01 * std::sin(i), 0.1, 0.99).normalized();
  }
  return eye;
}

}  // namespace

void WriteTestScan(const fs::path& dir, const TestScanOptions& options) {
  RgbdScan scan;
  scan.root = dir;
  scan.camera = Camera::Pinhole(kWidth, kHeight, 30.5, 30.25, 15.5, 11.5);
  scan.depth_scale = 5000.0;
  for (int k = 0; k < options.frames; ++k) {
    const int64_t t_ns = kStartNs + k * options.frame_interval_ns;
    scan.rgb.push_back({t_ns, absl::StrCat("rgb/", k, ".png")});
    WriteImage(dir / scan.rgb.back().path, Noise(CV_8UC3, 100 + k));
    if (k == 2) continue;  // a dropped depth frame
    scan.depth.push_back({t_ns + 3'100'001, absl::StrCat("depth/", k, ".png")});
    WriteImage(dir / scan.depth.back().path, Noise(CV_16UC1, 200 + k));
  }
  const int64_t end_ns = kStartNs + options.frames * options.frame_interval_ns;
  scan.depth.push_back({end_ns + 500'000'000, "depth/extra.png"});  // pairs with nothing
  WriteImage(dir / scan.depth.back().path, Noise(CV_16UC1, 999));
  if (options.with_groundtruth) {
    for (int k = 0; k < options.frames * 3; ++k) scan.trajectory.push_back({kStartNs + k * 10'000'001LL, Pose(k)});
  }
  if (options.with_hd) {
    HdColourStream hd;
    hd.camera = Camera::Pinhole(64, 48, 61.0, 61.5, 31.5, 23.5);
    hd.rgb_from_hd = Pose(3);
    for (int k = 0; k < options.frames / 2; ++k) {
      hd.images.push_back({kStartNs + 1'000 + k * 100'000'000LL, absl::StrCat("hd/", k, ".jpg")});
      WriteImage(dir / hd.images.back().path, Noise(CV_8UC3, 300 + k));
    }
    scan.hd = hd;
  }
  ASSERT_TRUE(WriteTumScan(scan, dir).ok());
}

void WriteTestRecording(const fs::path& dir) {
  const TempDir scratch;
  Recording recording;
  recording.source_format = "neon";
  recording.device = "test glasses 42";
  recording.scene_camera = Camera::Pinhole(1280, 960, 900.5, 901.25, 640.5, 480.25);
  recording.scene_video.width = 1280;
  recording.scene_video.height = 960;
  recording.metadata["recording_id"] = "abc-123";
  constexpr int64_t kT0 = 1'700'000'000'000'000'000;
  for (int i = 0; i < 200; ++i) {
    GazeSample sample;
    sample.timestamp_ns = kT0 + i * 5'000'000LL + (i % 7);
    sample.valid = i % 17 != 5;
    if (sample.valid) sample.gaze_px = Eigen::Vector2d(640.1 + i * 0.37, 480.9 - i * 0.11);
    sample.left = Eye(i, sample.valid);
    sample.right = Eye(i + 1, sample.valid && i % 3 != 0);
    recording.gaze.push_back(sample);
  }
  for (int k = 0; k < 30; ++k) recording.scene_video.frame_timestamps_ns.push_back(kT0 + k * 33'333'333LL);
  recording.events.push_back({"fixation", kT0 + 10'000'000, kT0 + 300'000'000, "first"});
  recording.events.push_back({"blink", kT0 + 400'000'000, kT0 + 500'000'000, ""});
  ExtraStream eda{"eda", {"eda_uS"}, {}, {}};
  for (int k = 0; k < 10; ++k) {
    eda.timestamps_ns.push_back(kT0 + k * 100'000'000LL);
    eda.values.push_back(1.5 + 0.01 * k);
  }
  recording.streams.push_back(eda);
  std::string video(700 << 10, '\0');
  std::mt19937 rng(5);
  for (char& c : video) c = static_cast<char>(rng() & 0xff);
  recording.scene_video.video_path = scratch / "video.mp4";
  WriteTextFile(recording.scene_video.video_path, video);
  ASSERT_TRUE(WriteNeutralRecording(recording, dir).ok());
}

std::vector<pb::CaptureRequest> DrainSource(client::CaptureSource& source) {
  std::vector<pb::CaptureRequest> messages;
  while (true) {
    absl::StatusOr<std::optional<client::SourceMessage>> next = source.Next();
    EXPECT_TRUE(next.ok()) << next.status();
    if (!next.ok() || !next->has_value()) break;
    messages.push_back((*next)->request);
    messages.back().set_seq(static_cast<int64_t>(messages.size()));
  }
  return messages;
}

absl::Status AssembleMessages(const pb::CaptureOpen& open, const std::vector<pb::CaptureRequest>& messages,
                              const fs::path& out_dir) {
  size_t next = 0;
  return server::AssembleCapture(
      open,
      [&]() -> absl::StatusOr<std::optional<pb::CaptureRequest>> {
        if (next >= messages.size()) return std::optional<pb::CaptureRequest>();
        return std::optional<pb::CaptureRequest>(messages[next++]);
      },
      out_dir);
}

std::string ReadBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(in) << path;
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

namespace {

void ExpectSameImages(const fs::path& root_a, const std::vector<TimedFile>& a, const fs::path& root_b,
                      const std::vector<TimedFile>& b, std::string_view stream) {
  ASSERT_EQ(a.size(), b.size()) << stream;
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].timestamp_ns, b[i].timestamp_ns) << stream << " " << i;
    EXPECT_EQ(ReadBytes(root_a / a[i].path), ReadBytes(root_b / b[i].path)) << stream << " " << i;
  }
}

void ExpectSameEye(const std::optional<EyeSample>& a, const std::optional<EyeSample>& b, const std::string& where) {
  ASSERT_EQ(a.has_value(), b.has_value()) << where;
  if (!a) return;
  EXPECT_EQ(a->valid, b->valid) << where;
  EXPECT_EQ(a->gaze_px, b->gaze_px) << where;
  EXPECT_TRUE(a->pupil_diameter_mm == b->pupil_diameter_mm ||
              (std::isnan(a->pupil_diameter_mm) && std::isnan(b->pupil_diameter_mm)))
      << where;
  EXPECT_EQ(a->gaze_origin_mm, b->gaze_origin_mm) << where;
  EXPECT_EQ(a->gaze_direction, b->gaze_direction) << where;
}

}  // namespace

void ExpectSameScan(const fs::path& original, const fs::path& copy) {
  absl::StatusOr<RgbdScan> a = ReadScan(original);
  absl::StatusOr<RgbdScan> b = ReadScan(copy);
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_EQ(b->layout, ScanLayout::kTum);
  ExpectSameImages(a->root, a->rgb, b->root, b->rgb, "rgb");
  ExpectSameImages(a->root, a->depth, b->root, b->depth, "depth");
  ASSERT_EQ(a->hd.has_value(), b->hd.has_value());
  if (a->hd) {
    ExpectSameImages(a->root, a->hd->images, b->root, b->hd->images, "hd");
    EXPECT_EQ(a->hd->camera.fx, b->hd->camera.fx);
    EXPECT_TRUE(a->hd->rgb_from_hd.ToMatrix().isApprox(b->hd->rgb_from_hd.ToMatrix(), 1e-12));
  }
  EXPECT_EQ(a->frames.size(), b->frames.size());
  EXPECT_EQ(a->camera.width, b->camera.width);
  EXPECT_EQ(a->camera.fx, b->camera.fx);
  EXPECT_EQ(a->camera.fy, b->camera.fy);
  EXPECT_EQ(a->camera.cx, b->camera.cx);
  EXPECT_EQ(a->camera.cy, b->camera.cy);
  EXPECT_EQ(a->depth_scale, b->depth_scale);
  ASSERT_EQ(a->trajectory.size(), b->trajectory.size());
  for (size_t i = 0; i < a->trajectory.size(); ++i) {
    EXPECT_EQ(a->trajectory[i].timestamp_ns, b->trajectory[i].timestamp_ns);
    EXPECT_TRUE(a->trajectory[i].world_from_camera.ToMatrix().isApprox(b->trajectory[i].world_from_camera.ToMatrix(), 1e-12));
  }
}

void ExpectSameRecording(const Recording& a, const Recording& b) {
  ASSERT_EQ(a.gaze.size(), b.gaze.size());
  for (size_t i = 0; i < a.gaze.size(); ++i) {
    const std::string where = absl::StrCat("gaze ", i);
    EXPECT_EQ(a.gaze[i].timestamp_ns, b.gaze[i].timestamp_ns) << where;
    EXPECT_EQ(a.gaze[i].valid, b.gaze[i].valid) << where;
    if (a.gaze[i].valid) {
      EXPECT_EQ(a.gaze[i].gaze_px, b.gaze[i].gaze_px) << where;
    }
    ExpectSameEye(a.gaze[i].left, b.gaze[i].left, where + " left");
    ExpectSameEye(a.gaze[i].right, b.gaze[i].right, where + " right");
  }
  EXPECT_EQ(a.scene_video.frame_timestamps_ns, b.scene_video.frame_timestamps_ns);
  EXPECT_EQ(a.scene_video.width, b.scene_video.width);
  EXPECT_EQ(a.scene_video.height, b.scene_video.height);
  ASSERT_EQ(a.scene_camera.has_value(), b.scene_camera.has_value());
  if (a.scene_camera) {
    EXPECT_EQ(a.scene_camera->fx, b.scene_camera->fx);
  }
  ASSERT_EQ(a.events.size(), b.events.size());
  for (size_t i = 0; i < a.events.size(); ++i) {
    EXPECT_EQ(a.events[i].kind, b.events[i].kind);
    EXPECT_EQ(a.events[i].start_ns, b.events[i].start_ns);
    EXPECT_EQ(a.events[i].label, b.events[i].label);
  }
  ASSERT_EQ(a.streams.size(), b.streams.size());
  for (size_t i = 0; i < a.streams.size(); ++i) {
    EXPECT_EQ(a.streams[i].name, b.streams[i].name);
    EXPECT_EQ(a.streams[i].timestamps_ns, b.streams[i].timestamps_ns);
    EXPECT_EQ(a.streams[i].values, b.streams[i].values);
  }
  EXPECT_EQ(a.metadata, b.metadata);
  EXPECT_EQ(a.source_format, b.source_format);
  EXPECT_EQ(a.device, b.device);
  ASSERT_EQ(a.scene_video.video_path.empty(), b.scene_video.video_path.empty());
  if (!a.scene_video.video_path.empty()) {
    EXPECT_EQ(ReadBytes(a.scene_video.video_path), ReadBytes(b.scene_video.video_path));
  }
}

}  // namespace a3d::testing

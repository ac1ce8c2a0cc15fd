// Sources -> messages -> AssembleCapture -> the core readers: the assembled folder must hold
// the same capture as the source folder (same timestamps, byte-identical images and video,
// identical gaze values).
#include <set>

#include "client/capture/capture_test_data.h"
#include "client/capture/recording_source.h"
#include "client/capture/scan_folder_source.h"
#include "core/capture/recording_io.h"
#include "core/importers/detect.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d::testing {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

pb::CaptureOpen OpenOf(pb::CaptureKind kind) {
  pb::CaptureOpen open;
  open.set_kind(kind);
  return open;
}

TEST(ScanFolderSource, SendsFilesFirstThenEveryImageOnce) {
  const TempDir dir;
  WriteTestScan(dir / "scan");
  absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = client::OpenScanFolderSource(dir / "scan");
  ASSERT_TRUE(source.ok()) << source.status();
  EXPECT_EQ((*source)->kind(), pb::CAPTURE_KIND_SCAN);
  const std::vector<pb::CaptureRequest> messages = DrainSource(**source);
  ASSERT_GE(messages.size(), 2u);
  EXPECT_EQ(messages[0].file().path(), "camera.json");
  EXPECT_EQ(messages[0].file().data(), ReadBytes(dir / "scan" / "camera.json"));
  EXPECT_EQ(messages[1].file().path(), "groundtruth.txt");
  std::multiset<int64_t> colour, depth, hd;
  int pairs = 0, colour_only = 0, depth_only = 0;
  for (const pb::CaptureRequest& message : messages) {
    if (!message.has_rgbd()) continue;
    const pb::RgbdFrame& frame = message.rgbd();
    if (frame.hd()) {
      hd.insert(frame.color_timestamp_ns());
      EXPECT_EQ(frame.color_encoding(), "jpeg");
      continue;
    }
    if (!frame.color().empty()) colour.insert(frame.color_timestamp_ns());
    if (!frame.depth_png16().empty()) depth.insert(frame.depth_timestamp_ns());
    pairs += !frame.color().empty() && !frame.depth_png16().empty();
    colour_only += frame.depth_png16().empty();
    depth_only += frame.color().empty();
  }
  EXPECT_EQ(colour.size(), 8u);  // each image exactly once
  EXPECT_EQ(std::set<int64_t>(colour.begin(), colour.end()).size(), colour.size());
  EXPECT_EQ(depth.size(), 8u);   // 7 paired frames + the extra one
  EXPECT_EQ(hd.size(), 4u);
  EXPECT_EQ(pairs, 7);
  EXPECT_EQ(colour_only, 1);     // frame 2 lost its depth image
  EXPECT_EQ(depth_only, 1);      // the extra depth image pairs with nothing
}

TEST(ScanRoundTrip, AssembledTumFolderEqualsTheSource) {
  const TempDir dir;
  WriteTestScan(dir / "scan");
  absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = client::OpenScanFolderSource(dir / "scan");
  ASSERT_TRUE(source.ok()) << source.status();
  const std::vector<pb::CaptureRequest> messages = DrainSource(**source);
  const absl::Status status = AssembleMessages(OpenOf(pb::CAPTURE_KIND_SCAN), messages, dir / "out");
  ASSERT_TRUE(status.ok()) << status;
  ExpectSameScan(dir / "scan", dir / "out");
  EXPECT_EQ(ReadBytes(dir / "out" / "camera.json"), ReadBytes(dir / "scan" / "camera.json"));
  EXPECT_EQ(ReadBytes(dir / "out" / "groundtruth.txt"), ReadBytes(dir / "scan" / "groundtruth.txt"));
  EXPECT_TRUE(fs::exists(dir / "out" / "hd_rgb.txt"));
  // No staging folder is left beside the result.
  int entries = 0;
  for (const auto& entry : fs::directory_iterator(dir.path())) entries += entry.path().filename() != "scan";
  EXPECT_EQ(entries, 1);
}

TEST(ScanRoundTrip, MessagesInAnyOrderAssembleTheSameFolder) {
  const TempDir dir;
  WriteTestScan(dir / "scan", {.frames = 5, .with_hd = false, .with_groundtruth = false});
  absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = client::OpenScanFolderSource(dir / "scan");
  ASSERT_TRUE(source.ok()) << source.status();
  std::vector<pb::CaptureRequest> messages = DrainSource(**source);
  std::reverse(messages.begin(), messages.end());  // images arrive latest first
  for (size_t i = 0; i < messages.size(); ++i) messages[i].set_seq(static_cast<int64_t>(i + 1));
  const absl::Status status = AssembleMessages(OpenOf(pb::CAPTURE_KIND_SCAN), messages, dir / "out");
  ASSERT_TRUE(status.ok()) << status;
  ExpectSameScan(dir / "scan", dir / "out");
}

TEST(ScanRoundTrip, ImageFolderLayoutOfRealDataBecomesTum) {
  A3D_REQUIRE_SHARED_DATA(icl, "rgbd/icl_5frames_gt");
  const TempDir dir;
  absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = client::OpenScanFolderSource(icl);
  ASSERT_TRUE(source.ok()) << source.status();
  const absl::Status status = AssembleMessages(OpenOf(pb::CAPTURE_KIND_SCAN), DrainSource(**source), dir / "out");
  ASSERT_TRUE(status.ok()) << status;
  ExpectSameScan(icl, dir / "out");  // incl. ICL's negative fy, depth scale 5000 and poses
}

TEST(RecordingSource, BatchesGazeAndChunksVideoInterleavedByTime) {
  const TempDir dir;
  WriteTestRecording(dir / "rec");
  absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = client::OpenRecordingSource(dir / "rec");
  ASSERT_TRUE(source.ok()) << source.status();
  EXPECT_EQ((*source)->kind(), pb::CAPTURE_KIND_RECORDING);
  EXPECT_THAT((*source)->device(), HasSubstr("test glasses 42"));
  const std::vector<pb::CaptureRequest> messages = DrainSource(**source);
  ASSERT_FALSE(messages.empty());
  EXPECT_EQ(messages[0].file().path(), "recording.json");
  std::set<std::string> files;
  int gaze_batches = 0, gaze_samples = 0, video_chunks = 0, first_video = -1, last_gaze = -1;
  for (size_t i = 0; i < messages.size(); ++i) {
    const pb::CaptureRequest& m = messages[i];
    if (m.has_file()) files.insert(m.file().path());
    if (m.has_gaze()) {
      ++gaze_batches;
      gaze_samples += m.gaze().samples_size();
      const int64_t span = m.gaze().samples().rbegin()->timestamp_ns() - m.gaze().samples(0).timestamp_ns();
      EXPECT_LT(span, 100'000'000) << "a batch holds under 100 ms of gaze";
      last_gaze = static_cast<int>(i);
    }
    if (m.has_video()) {
      EXPECT_LE(m.video().data().size(), 256u << 10);
      EXPECT_EQ(m.video().file_name(), "scene.mp4");
      if (first_video < 0) first_video = static_cast<int>(i);
      ++video_chunks;
    }
  }
  EXPECT_EQ(files, (std::set<std::string>{"recording.json", "events.csv", "streams/eda.csv"}));
  EXPECT_EQ(gaze_samples, 200);
  EXPECT_EQ(gaze_batches, 10);
  EXPECT_EQ(video_chunks, 3);  // 700 KiB in 256 KiB chunks
  EXPECT_LT(first_video, last_gaze) << "video and gaze interleave by time";
}

TEST(RecordingRoundTrip, AssembledNeutralFolderEqualsTheSourceFileByFile) {
  const TempDir dir;
  WriteTestRecording(dir / "rec");
  absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = client::OpenRecordingSource(dir / "rec");
  ASSERT_TRUE(source.ok()) << source.status();
  const absl::Status status = AssembleMessages(OpenOf(pb::CAPTURE_KIND_RECORDING), DrainSource(**source), dir / "out");
  ASSERT_TRUE(status.ok()) << status;
  absl::StatusOr<Recording> original = ReadNeutralRecording(dir / "rec");
  absl::StatusOr<Recording> copy = ReadNeutralRecording(dir / "out");
  ASSERT_TRUE(original.ok()) << original.status();
  ASSERT_TRUE(copy.ok()) << copy.status();
  ExpectSameRecording(*original, *copy);
  for (const char* file : {"recording.json", "gaze.csv", "scene_timestamps.csv", "events.csv", "streams/eda.csv",
                           "scene.mp4"}) {
    EXPECT_EQ(ReadBytes(dir / "out" / file), ReadBytes(dir / "rec" / file)) << file;
  }
}

TEST(RecordingRoundTrip, RealTobiiExportWithVideo) {
  A3D_REQUIRE_SHARED_DATA(tobii, "etg/tobii_g2_mobilegazemapping/gazeData_world.tsv");
  const TempDir dir;
  absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = client::OpenRecordingSource(tobii);
  ASSERT_TRUE(source.ok()) << source.status();
  const absl::Status status = AssembleMessages(OpenOf(pb::CAPTURE_KIND_RECORDING), DrainSource(**source), dir / "out");
  ASSERT_TRUE(status.ok()) << status;
  absl::StatusOr<Recording> original = ImportRecording(tobii, "auto", {});
  absl::StatusOr<Recording> copy = ReadNeutralRecording(dir / "out");
  ASSERT_TRUE(original.ok()) << original.status();
  ASSERT_TRUE(copy.ok()) << copy.status();
  EXPECT_GT(copy->gaze.size(), 10u);
  EXPECT_EQ(copy->scene_video.video_path.filename(), "scene.mp4");
  ExpectSameRecording(*original, *copy);  // incl. the H.264 file, byte for byte
}

TEST(RecordingSource, MissingRecordingNamesThePath) {
  const TempDir dir;
  absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = client::OpenRecordingSource(dir / "nothing");
  ASSERT_FALSE(source.ok());
  EXPECT_THAT(std::string(source.status().message()), HasSubstr("nothing"));
}

}  // namespace
}  // namespace a3d::testing

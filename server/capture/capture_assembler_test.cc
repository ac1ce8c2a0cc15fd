// ValidateCaptureMessage and AssembleCapture on hand-made messages: what is refused, with
// which message, and that a failed assembly leaves nothing behind.
#include "server/capture/capture_assembler.h"

#include <filesystem>
#include <string>
#include <vector>

#include "core/scan/scan_reader.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d::server {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// A PNG signature and IHDR chunk (the readers here look no further).
std::string PngHeader(int bit_depth, int colour_type) {
  std::string png = "\x89PNG\r\n\x1a\n";
  png += std::string("\0\0\0\x0dIHDR", 8);
  png += std::string("\0\0\0\x20\0\0\0\x18", 8);  // 32 x 24
  png += static_cast<char>(bit_depth);
  png += static_cast<char>(colour_type);
  png += std::string("\0\0\0\0\0\0\0\0\0\0", 7);
  return png;
}
const std::string kDepthPng = PngHeader(16, 0);
const std::string kColourPng = PngHeader(8, 2);
const std::string kJpeg = "\xff\xd8\xff\xe0 jpeg body";

pb::CaptureOpen Open(pb::CaptureKind kind) {
  pb::CaptureOpen open;
  open.set_kind(kind);
  return open;
}

pb::CaptureRequest File(int64_t seq, const std::string& path, const std::string& data) {
  pb::CaptureRequest r;
  r.set_seq(seq);
  r.mutable_file()->set_path(path);
  r.mutable_file()->set_data(data);
  return r;
}

pb::CaptureRequest Frame(int64_t seq, int64_t t_ns, bool with_depth = true) {
  pb::CaptureRequest r;
  r.set_seq(seq);
  r.mutable_rgbd()->set_color_timestamp_ns(t_ns);
  r.mutable_rgbd()->set_color(kColourPng);
  r.mutable_rgbd()->set_color_encoding("png");
  if (with_depth) {
    r.mutable_rgbd()->set_depth_timestamp_ns(t_ns + 1000);
    r.mutable_rgbd()->set_depth_png16(kDepthPng);
  }
  return r;
}

pb::CaptureRequest Video(int64_t seq, int64_t offset, const std::string& data, const std::string& name = "scene.mp4") {
  pb::CaptureRequest r;
  r.set_seq(seq);
  r.mutable_video()->set_file_name(name);
  r.mutable_video()->set_offset(offset);
  r.mutable_video()->set_data(data);
  return r;
}

pb::CaptureRequest Gaze(int64_t seq, std::vector<int64_t> timestamps_ns) {
  pb::CaptureRequest r;
  r.set_seq(seq);
  for (int64_t t : timestamps_ns) {
    pb::GazeSample* s = r.mutable_gaze()->add_samples();
    s->set_timestamp_ns(t);
    s->set_valid(true);
    s->set_x_px(10.5);
    s->set_y_px(20.25);
  }
  return r;
}

const std::string kRecordingJson =
    R"({"format": "attention3d.recording", "version": 1, "scene_video": "scene.mp4", "scene_size": [64, 48]})";

absl::Status Assemble(pb::CaptureKind kind, const std::vector<pb::CaptureRequest>& messages, const fs::path& out) {
  size_t next = 0;
  return AssembleCapture(Open(kind),
                         [&]() -> absl::StatusOr<std::optional<pb::CaptureRequest>> {
                           if (next >= messages.size()) return std::optional<pb::CaptureRequest>();
                           return std::optional<pb::CaptureRequest>(messages[next++]);
                         },
                         out);
}

void ExpectRefused(const pb::CaptureOpen& open, const pb::CaptureRequest& request, const std::string& words) {
  const absl::Status status = ValidateCaptureMessage(open, request);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
  EXPECT_THAT(std::string(status.message()), HasSubstr(words)) << request.ShortDebugString().substr(0, 200);
}

// Nothing at `out` and no hidden staging folder beside it.
void ExpectNothingLeft(const fs::path& parent, const fs::path& out) {
  EXPECT_FALSE(fs::exists(out));
  for (const auto& entry : fs::directory_iterator(parent)) ADD_FAILURE() << "left behind: " << entry.path();
}

TEST(ValidateCaptureMessage, AcceptsWellFormedMessages) {
  EXPECT_TRUE(ValidateCaptureMessage(Open(pb::CAPTURE_KIND_SCAN), File(1, "camera.json", "{}")).ok());
  EXPECT_TRUE(ValidateCaptureMessage(Open(pb::CAPTURE_KIND_SCAN), Frame(2, 100)).ok());
  EXPECT_TRUE(ValidateCaptureMessage(Open(pb::CAPTURE_KIND_RECORDING), File(1, "streams/imu.csv", "t")).ok());
  EXPECT_TRUE(ValidateCaptureMessage(Open(pb::CAPTURE_KIND_RECORDING), Gaze(3, {1, 2, 2, 5})).ok());
  EXPECT_TRUE(ValidateCaptureMessage(Open(pb::CAPTURE_KIND_RECORDING), Video(4, 0, "abc")).ok());
}

TEST(ValidateCaptureMessage, RefusesUnsafeOrReservedPaths) {
  const pb::CaptureOpen scan = Open(pb::CAPTURE_KIND_SCAN);
  ExpectRefused(scan, File(1, "../etc/passwd", "x"), "'..'");
  ExpectRefused(scan, File(1, "/etc/passwd", "x"), "absolute");
  ExpectRefused(scan, File(1, "a//b", "x"), "empty path component");
  ExpectRefused(scan, File(1, "a/./b", "x"), "'.' or '..'");
  ExpectRefused(scan, File(1, "a\\b", "x"), "may only contain");
  ExpectRefused(scan, File(1, "", "x"), "file path is empty");
  ExpectRefused(scan, File(1, "rgb.txt", "x"), "written by the server");
  ExpectRefused(scan, File(1, "depth/1.png", "x"), "written by the server");
  ExpectRefused(Open(pb::CAPTURE_KIND_RECORDING), File(1, "gaze.csv", "x"), "written by the server");
  ExpectRefused(Open(pb::CAPTURE_KIND_RECORDING), Video(1, 0, "x", "dir/scene.mp4"), "plain file name");
  ExpectRefused(Open(pb::CAPTURE_KIND_RECORDING), Video(1, 0, "x", "recording.json"), "name of a recording file");
}

TEST(ValidateCaptureMessage, RefusesBadImages) {
  const pb::CaptureOpen scan = Open(pb::CAPTURE_KIND_SCAN);
  pb::CaptureRequest eight_bit_depth = Frame(1, 100);
  eight_bit_depth.mutable_rgbd()->set_depth_png16(PngHeader(8, 0));
  ExpectRefused(scan, eight_bit_depth, "16-bit greyscale PNG");
  pb::CaptureRequest colour_depth = Frame(1, 100);
  colour_depth.mutable_rgbd()->set_depth_png16(PngHeader(16, 2));
  ExpectRefused(scan, colour_depth, "colour type 2");
  pb::CaptureRequest jpeg_depth = Frame(1, 100);
  jpeg_depth.mutable_rgbd()->set_depth_png16(kJpeg);
  ExpectRefused(scan, jpeg_depth, "depth image is not a PNG");
  pb::CaptureRequest truncated = Frame(1, 100);
  truncated.mutable_rgbd()->set_depth_png16(kDepthPng.substr(0, 20));
  ExpectRefused(scan, truncated, "truncated PNG");
  pb::CaptureRequest wrong_encoding = Frame(1, 100);
  wrong_encoding.mutable_rgbd()->set_color_encoding("jpeg");
  ExpectRefused(scan, wrong_encoding, "not a JPEG");
  pb::CaptureRequest unknown_encoding = Frame(1, 100);
  unknown_encoding.mutable_rgbd()->set_color_encoding("webp");
  ExpectRefused(scan, unknown_encoding, "'webp' is not one of");
  pb::CaptureRequest hd_with_depth = Frame(1, 100);
  hd_with_depth.mutable_rgbd()->set_hd(true);
  ExpectRefused(scan, hd_with_depth, "HD frames are colour only");
  pb::CaptureRequest negative = Frame(1, -5);
  ExpectRefused(scan, negative, "negative");
  pb::CaptureRequest empty;
  empty.set_seq(1);
  empty.mutable_rgbd();
  ExpectRefused(scan, empty, "neither a colour nor a depth image");
}

TEST(ValidateCaptureMessage, RefusesBadGazeFramesAndEnvelope) {
  const pb::CaptureOpen recording = Open(pb::CAPTURE_KIND_RECORDING);
  ExpectRefused(recording, Gaze(1, {5, 3}), "earlier than sample 0");
  pb::CaptureRequest nan_gaze = Gaze(1, {5});
  nan_gaze.mutable_gaze()->mutable_samples(0)->set_x_px(std::nan(""));
  ExpectRefused(recording, nan_gaze, "valid but x_px/y_px not finite");
  pb::CaptureRequest frames;
  frames.set_seq(1);
  frames.mutable_scene_frames()->add_timestamps_ns(10);
  frames.mutable_scene_frames()->add_timestamps_ns(10);
  ExpectRefused(recording, frames, "is not after frame 0");
  ExpectRefused(recording, Frame(1, 100), "does not belong in a recording");
  ExpectRefused(Open(pb::CAPTURE_KIND_SCAN), Gaze(1, {1}), "does not belong in a scan");
  pb::CaptureRequest no_payload;
  no_payload.set_seq(1);
  ExpectRefused(recording, no_payload, "no payload");
  ExpectRefused(recording, Gaze(0, {1}), "numbered from 1");
  pb::CaptureRequest finish;
  finish.mutable_finish()->set_last_seq(3);
  ExpectRefused(recording, finish, "not a data message");
  CaptureLimits small;
  small.max_message_bytes = 100;
  const absl::Status big = ValidateCaptureMessage(recording, Video(1, 0, std::string(200, 'v')), small);
  EXPECT_THAT(std::string(big.message()), HasSubstr("over the limit of 100 bytes"));
  EXPECT_EQ(ValidateCaptureOpen(Open(pb::CAPTURE_KIND_UNSPECIFIED)).code(), absl::StatusCode::kInvalidArgument);
}

TEST(AssembleCapture, MinimalScanReadsBack) {
  const testing::TempDir dir;
  const absl::Status status = Assemble(pb::CAPTURE_KIND_SCAN, {Frame(1, 1'000'000'000), Frame(2, 1'033'000'000)},
                                       dir / "scan");
  ASSERT_TRUE(status.ok()) << status;
  absl::StatusOr<RgbdScan> scan = ReadScan(dir / "scan");
  ASSERT_TRUE(scan.ok()) << scan.status();
  EXPECT_EQ(scan->frames.size(), 2u);
  EXPECT_EQ(scan->rgb[0].path, "rgb/1.000000.png");
  EXPECT_EQ(scan->depth[1].timestamp_ns, 1'033'001'000);
  EXPECT_TRUE(scan->intrinsics_defaulted);  // no camera.json was sent
}

TEST(AssembleCapture, GapInVideoOffsetsIsRefusedAndLeavesNothing) {
  const testing::TempDir dir;
  fs::create_directories(dir / "parent");
  const absl::Status status = Assemble(
      pb::CAPTURE_KIND_RECORDING,
      {File(1, "recording.json", kRecordingJson), Video(2, 0, "0123"), Video(3, 6, "6789")}, dir / "parent" / "rec");
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(status.message()), HasSubstr("seq 3"));
  EXPECT_THAT(std::string(status.message()), HasSubstr("offset 6, expected 4 (a gap"));
  ExpectNothingLeft(dir / "parent", dir / "parent" / "rec");
}

TEST(AssembleCapture, OverlappingVideoAndSecondVideoAreRefused) {
  const testing::TempDir dir;
  absl::Status status = Assemble(pb::CAPTURE_KIND_RECORDING,
                                 {File(1, "recording.json", kRecordingJson), Video(2, 0, "0123"), Video(3, 2, "23")},
                                 dir / "a");
  EXPECT_THAT(std::string(status.message()), HasSubstr("overlaps"));
  status = Assemble(pb::CAPTURE_KIND_RECORDING,
                    {File(1, "recording.json", kRecordingJson), Video(2, 0, "0123"), Video(3, 4, "45", "other.mp4")},
                    dir / "b");
  EXPECT_THAT(std::string(status.message()), HasSubstr("one video per recording"));
}

TEST(AssembleCapture, RecordingWithGazeAndVideoReadsBack) {
  const testing::TempDir dir;
  pb::CaptureRequest frames;
  frames.set_seq(4);
  frames.mutable_scene_frames()->add_timestamps_ns(100);
  frames.mutable_scene_frames()->add_timestamps_ns(200);
  const absl::Status status = Assemble(
      pb::CAPTURE_KIND_RECORDING,
      {File(1, "recording.json", kRecordingJson), Gaze(2, {100, 150}), Video(3, 0, "01234"), frames,
       Gaze(5, {150, 210}), Video(6, 5, "56789")},
      dir / "rec");
  ASSERT_TRUE(status.ok()) << status;
  EXPECT_EQ(testing::ReadTextFile(dir / "rec" / "scene.mp4"), "0123456789");
  EXPECT_EQ(testing::ReadTextFile(dir / "rec" / "gaze.csv"),
            "timestamp_ns,x_px,y_px,valid\n100,10.5,20.25,1\n150,10.5,20.25,1\n150,10.5,20.25,1\n210,10.5,20.25,1\n");
  EXPECT_EQ(testing::ReadTextFile(dir / "rec" / "scene_timestamps.csv"), "frame_index,timestamp_ns\n0,100\n1,200\n");
}

TEST(AssembleCapture, OrderAndCompletenessAcrossMessagesAreChecked) {
  const testing::TempDir dir;
  const auto message = [&](const std::vector<pb::CaptureRequest>& messages, pb::CaptureKind kind) {
    static int n = 0;
    return std::string(Assemble(kind, messages, dir / ("out" + std::to_string(n++))).message());
  };
  EXPECT_THAT(message({Frame(1, 100), Frame(3, 200)}, pb::CAPTURE_KIND_SCAN), HasSubstr("seq 3 follows seq 1"));
  EXPECT_THAT(message({Frame(1, 100), Frame(2, 100)}, pb::CAPTURE_KIND_SCAN),
              HasSubstr("rgb image at timestamp_ns 100 was already streamed in seq 1"));
  EXPECT_THAT(message({Frame(1, 100, /*with_depth=*/false)}, pb::CAPTURE_KIND_SCAN),
              HasSubstr("1 colour and 0 depth images"));
  pb::CaptureRequest hd = Frame(2, 300, false);
  hd.mutable_rgbd()->set_hd(true);
  EXPECT_THAT(message({Frame(1, 100), hd}, pb::CAPTURE_KIND_SCAN), HasSubstr("no camera.json with an 'hd_camera'"));
  const std::string bad_camera = message({File(1, "camera.json", "{not json"), Frame(2, 100)}, pb::CAPTURE_KIND_SCAN);
  EXPECT_THAT(bad_camera, HasSubstr("camera.json:1: not valid JSON"));
  EXPECT_THAT(bad_camera, ::testing::Not(HasSubstr(".partial")));  // names the folder asked for
  const std::string bad_pose =
      message({File(1, "groundtruth.txt", "1.0 0 0 0 0 0 0 2\n"), Frame(2, 100)}, pb::CAPTURE_KIND_SCAN);
  EXPECT_THAT(bad_pose, HasSubstr("does not read back"));
  EXPECT_THAT(bad_pose, HasSubstr("groundtruth.txt:1"));
  EXPECT_THAT(message({File(1, "a.txt", "x"), File(2, "a.txt", "y")}, pb::CAPTURE_KIND_SCAN),
              HasSubstr("'a.txt' was already streamed"));
  EXPECT_THAT(message({Gaze(1, {100})}, pb::CAPTURE_KIND_RECORDING), HasSubstr("no recording.json"));
  EXPECT_THAT(message({File(1, "recording.json", kRecordingJson), Gaze(2, {100}), Gaze(3, {50})},
                      pb::CAPTURE_KIND_RECORDING),
              HasSubstr("earlier than the last one streamed before"));
  EXPECT_THAT(message({File(1, "recording.json", kRecordingJson)}, pb::CAPTURE_KIND_RECORDING),
              HasSubstr("scene.mp4"));  // named in recording.json but never streamed
  const std::string other_video = R"({"format": "attention3d.recording", "version": 1, "scene_video": "x.mp4"})";
  EXPECT_THAT(message({File(1, "recording.json", other_video), File(2, "x.mp4", "v"), Video(3, 0, "01")},
                      pb::CAPTURE_KIND_RECORDING),
              HasSubstr("recording.json names scene_video 'x.mp4'"));
}

TEST(AssembleCapture, ExistingOutputAndSourceErrors) {
  const testing::TempDir dir;
  fs::create_directories(dir / "exists");
  EXPECT_EQ(Assemble(pb::CAPTURE_KIND_SCAN, {Frame(1, 100)}, dir / "exists").code(), absl::StatusCode::kAlreadyExists);
  fs::create_directories(dir / "parent");
  const absl::Status status = AssembleCapture(
      Open(pb::CAPTURE_KIND_SCAN),
      []() -> absl::StatusOr<std::optional<pb::CaptureRequest>> { return absl::DataLossError("message file 7 is corrupt"); },
      dir / "parent" / "scan");
  EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(status.message()), HasSubstr("message file 7 is corrupt"));
  ExpectNothingLeft(dir / "parent", dir / "parent" / "scan");
}

}  // namespace
}  // namespace a3d::server

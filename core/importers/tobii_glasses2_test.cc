#include <algorithm>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "core/importers/importer.h"
#include "core/importers/importer_test_util.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

constexpr char kSample[] = "etg/tobii_g2_glassesviewer";

// 1-based number of the `occurrence`-th line containing `needle`.
int FindLine(const std::string& text, absl::string_view needle, int occurrence = 1) {
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_number;
    if (line.find(needle) != absl::string_view::npos && --occurrence == 0) return line_number;
  }
  return -1;
}

std::string Line(const std::string& text, int line_number) {
  std::vector<std::string> lines = absl::StrSplit(text, '\n');
  return lines.at(line_number - 1);
}

// A writable copy of the sample whose livedata is replaced by `edit(decompressed)`.
class G2CorruptedCopy {
 public:
  explicit G2CorruptedCopy(const fs::path& sample) {
    testing::CopyTree(sample, dir_.path());
    livedata_ = dir_.path() / "segments" / "1" / "livedata.json.gz";
    text_ = testing::ReadGzipFile(livedata_);
  }
  void Rewrite(const std::string& text) { testing::WriteGzipFile(livedata_, text); }
  const std::string& text() const { return text_; }
  const fs::path& dir() const { return dir_.path(); }
  const fs::path& livedata() const { return livedata_; }

 private:
  testing::TempDir dir_;
  fs::path livedata_;
  std::string text_;
};

TEST(TobiiGlasses2Test, ImportsTheGlassesViewerSample) {
  A3D_REQUIRE_SHARED_DATA(sample, kSample);
  auto recording = ImportTobiiGlasses2(sample, ImportOptions());
  ASSERT_TRUE(recording.ok()) << recording.status();
  EXPECT_EQ(recording->source_format, "tobii_g2");
  // recording.json: rec_et_samples 1424, rec_et_valid_samples 1331.
  ASSERT_EQ(recording->gaze.size(), 1424u);
  EXPECT_EQ(testing::CountValidGaze(*recording), 1331);
  EXPECT_EQ(recording->gaze.front().timestamp_ns, 484678568000);
  EXPECT_EQ(recording->gaze.back().timestamp_ns - recording->gaze.front().timestamp_ns,
            28723466000);  // 28.7 s; recording.json rec_length 28
  // First record: gp [0.5234, 0.4100] on the 1920x1080 scene image.
  EXPECT_NEAR(recording->gaze.front().gaze_px.x(), 0.5234 * 1920 - 0.5, 1e-9);
  EXPECT_NEAR(recording->gaze.front().gaze_px.y(), 0.4100 * 1080 - 0.5, 1e-9);
  EXPECT_TRUE(ValidateRecording(*recording).ok());
  EXPECT_EQ(recording->metadata.at("recording_id"), "gzz7stc");
  EXPECT_EQ(recording->metadata.at("recording_name"), "Recording011");
  EXPECT_EQ(recording->metadata.at("participant_name"), "Roy005");
  EXPECT_EQ(recording->device, "Tobii Pro Glasses 2 TG02G-010105956192");
  EXPECT_TRUE(recording->scene_video.video_path.empty());
  EXPECT_TRUE(recording->scene_video.frame_timestamps_ns.empty());
}

TEST(TobiiGlasses2Test, ReadsEyesStreamsEventsAndCalibration) {
  A3D_REQUIRE_SHARED_DATA(sample, kSample);
  auto recording = ImportTobiiGlasses2(sample, ImportOptions());
  ASSERT_TRUE(recording.ok()) << recording.status();
  int left_valid = 0, right_valid = 0;
  for (const GazeSample& s : recording->gaze) {
    ASSERT_TRUE(s.left && s.right);
    left_valid += s.left->valid;
    right_valid += s.right->valid;
  }
  EXPECT_EQ(left_valid, 1329);  // valid "gd" records per eye in livedata
  EXPECT_EQ(right_valid, 1315);
  EXPECT_GT(recording->gaze.front().left->pupil_diameter_mm, 1.0);
  const ExtraStream* accel = testing::FindStream(*recording, "accelerometer");
  const ExtraStream* gyro = testing::FindStream(*recording, "gyroscope");
  ASSERT_TRUE(accel && gyro);
  EXPECT_EQ(accel->timestamps_ns.size(), 2966u);
  EXPECT_EQ(gyro->timestamps_ns.size(), 2685u);
  EXPECT_NEAR(accel->values[1], -10.146, 1e-9);  // gravity on the y axis, m/s^2
  ASSERT_NE(testing::FindStream(*recording, "gaze_point_3d"), nullptr);
  EXPECT_EQ(recording->events.size(), 33u);  // sync port records
  // et.tslv.gz camera record.
  ASSERT_TRUE(recording->scene_camera.has_value());
  EXPECT_EQ(recording->metadata.at("scene_camera_source"), "device");
  EXPECT_EQ(recording->scene_camera->width, 1920);
  EXPECT_EQ(recording->scene_camera->height, 1080);
  EXPECT_NEAR(recording->scene_camera->fx, 1136.65, 0.01);
  EXPECT_NEAR(recording->scene_camera->cx, 921.13, 0.01);
  EXPECT_EQ(recording->scene_camera->distortion.size(), 5u);
}

TEST(TobiiGlasses2Test, AcceptsTheSegmentFolderAndTheGzFile) {
  A3D_REQUIRE_SHARED_DATA(sample, kSample);
  const fs::path segment = sample / "segments" / "1";
  for (const fs::path& path : {segment, segment / "livedata.json.gz"}) {
    auto recording = ImportTobiiGlasses2(path, ImportOptions());
    ASSERT_TRUE(recording.ok()) << path << ": " << recording.status();
    EXPECT_EQ(recording->gaze.size(), 1424u);
    EXPECT_EQ(recording->metadata.at("recording_id"), "gzz7stc");
  }
}

// `livedata` with every "ts" moved by `offset_us`.
std::string ShiftTimestamps(const std::string& livedata, int64_t offset_us) {
  std::string out;
  for (absl::string_view line : absl::StrSplit(livedata, '\n')) {
    const size_t at = line.find("\"ts\":");
    if (at == absl::string_view::npos) {
      absl::StrAppend(&out, line, "\n");
      continue;
    }
    const size_t begin = at + 5;
    const size_t end = line.find(',', begin);
    const int64_t ts = std::stoll(std::string(line.substr(begin, end - begin)));
    absl::StrAppend(&out, line.substr(0, begin), ts + offset_us, line.substr(end), "\n");
  }
  return out;
}

TEST(TobiiGlasses2Test, ConcatenatesSegmentsInNumericOrder) {
  A3D_REQUIRE_SHARED_DATA(sample, kSample);
  testing::TempDir dir;
  testing::CopyTree(sample, dir.path());
  const std::string livedata =
      testing::ReadGzipFile(sample / "segments" / "1" / "livedata.json.gz");
  // Segment 10 must come after segment 2 (numeric, not lexical order).
  testing::WriteGzipFile(dir / "segments" / "2" / "livedata.json.gz",
                         ShiftTimestamps(livedata, 60000000));
  testing::WriteGzipFile(dir / "segments" / "10" / "livedata.json.gz",
                         ShiftTimestamps(livedata, 120000000));
  auto recording = ImportTobiiGlasses2(dir.path(), ImportOptions());
  ASSERT_TRUE(recording.ok()) << recording.status();
  ASSERT_EQ(recording->gaze.size(), 3u * 1424);
  EXPECT_EQ(testing::CountValidGaze(*recording), 3 * 1331);
  EXPECT_EQ(recording->gaze.back().timestamp_ns, (513402034 + 120000000) * int64_t{1000});
  EXPECT_EQ(recording->metadata.at("segments"), "3");
  // gidx repeats across the copies; eyes are joined within their own segment.
  EXPECT_TRUE(recording->gaze[1424].left.has_value());
}

TEST(TobiiGlasses2Test, TimesSceneFramesThroughTheVtsRecords) {
  A3D_REQUIRE_SHARED_DATA(sample, kSample);
  testing::TempDir dir;
  ImportOptions options;
  options.video_path = dir / "fullstream.mp4";
  if (!testing::MakeTestVideo(*options.video_path, 320, 180, 25, 10)) GTEST_SKIP() << "no ffmpeg";
  auto recording = ImportTobiiGlasses2(sample, options);
  ASSERT_TRUE(recording.ok()) << recording.status();
  // First vts record {"ts":485478112,"vts":0}: video time 0 is device time 485478112 us.
  const auto& frames = recording->scene_video.frame_timestamps_ns;
  ASSERT_EQ(frames.size(), 10u);
  EXPECT_EQ(frames[0], 485478112000);
  EXPECT_EQ(frames[1] - frames[0], 40000000);
  EXPECT_EQ(recording->scene_camera->width, 320);  // calibration rescaled to the video
  EXPECT_NEAR(recording->gaze.front().gaze_px.x(), 0.5234 * 320 - 0.5, 1e-9);
}

TEST(TobiiGlasses2CorruptionTest, TruncatedGzip) {
  A3D_REQUIRE_SHARED_DATA(sample, kSample);
  G2CorruptedCopy copy(sample);
  testing::TruncateFile(copy.livedata(), 0.5);
  auto recording = ImportTobiiGlasses2(copy.dir(), ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(recording.status().message(), HasSubstr("livedata.json.gz"));
  EXPECT_THAT(recording.status().message(), HasSubstr("truncated"));
}

TEST(TobiiGlasses2CorruptionTest, GarbledLine) {
  A3D_REQUIRE_SHARED_DATA(sample, kSample);
  G2CorruptedCopy copy(sample);
  copy.Rewrite(testing::ReplaceLine(copy.text(), 118, "{\"ts\":484738513,\"s\":0,\"gidx\""));
  auto recording = ImportTobiiGlasses2(copy.dir(), ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(recording.status().message(),
              HasSubstr("livedata.json.gz: record 118: invalid JSON"));
}

TEST(TobiiGlasses2CorruptionTest, GazeTimestampGoingBackwards) {
  A3D_REQUIRE_SHARED_DATA(sample, kSample);
  G2CorruptedCopy copy(sample);
  // The second gp record (line 78) moved before the first (ts 484678568).
  const int line = FindLine(copy.text(), "\"gp\":", 2);
  ASSERT_EQ(line, 78);
  copy.Rewrite(testing::ReplaceLine(
      copy.text(), line, "{\"ts\":484678000,\"s\":0,\"gidx\":2766,\"l\":430480,\"gp\":[0.5,0.4]}"));
  auto recording = ImportTobiiGlasses2(copy.dir(), ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(recording.status().message(),
              HasSubstr("livedata.json.gz: record 78: gp ts 484678000 is earlier than the "
                        "previous 484678568"));
}

TEST(TobiiGlasses2CorruptionTest, NaNInAValidGazePoint) {
  A3D_REQUIRE_SHARED_DATA(sample, kSample);
  G2CorruptedCopy copy(sample);
  std::string line = Line(copy.text(), 70);
  line.replace(line.find("[0.5234,0.4100]"), 15, "[NaN,0.4100]");
  copy.Rewrite(testing::ReplaceLine(copy.text(), 70, line));
  auto recording = ImportTobiiGlasses2(copy.dir(), ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(recording.status().message(),
              HasSubstr("livedata.json.gz: record 70: field gp is NaN"));
}

TEST(TobiiGlasses2CorruptionTest, MissingTimestampField) {
  A3D_REQUIRE_SHARED_DATA(sample, kSample);
  G2CorruptedCopy copy(sample);
  copy.Rewrite(testing::ReplaceLine(copy.text(), 5, "{\"s\":0,\"ac\":[0.039,-10.230,0.865]}"));
  auto recording = ImportTobiiGlasses2(copy.dir(), ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(recording.status().message(),
              HasSubstr("livedata.json.gz: record 5: missing field ts"));
}

TEST(TobiiGlasses2CorruptionTest, TruncatedSceneVideo) {
  A3D_REQUIRE_SHARED_DATA(sample, kSample);
  testing::TempDir dir;
  testing::CopyTree(sample, dir.path());
  const fs::path video = dir / "segments" / "1" / "fullstream.mp4";
  if (!testing::MakeTestVideo(video, 320, 180, 25, 50)) GTEST_SKIP() << "no ffmpeg";
  testing::TruncateFile(video, 0.6);
  auto recording = ImportTobiiGlasses2(dir.path(), ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(recording.status().message(), HasSubstr("fullstream.mp4"));
}

TEST(TobiiGlasses2Test, NotARecording) {
  testing::TempDir dir;
  auto recording = ImportTobiiGlasses2(dir.path(), ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(recording.status().message(), HasSubstr("livedata.json.gz"));
}

}  // namespace
}  // namespace a3d

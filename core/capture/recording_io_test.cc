#include "core/capture/recording_io.h"

#include <cmath>
#include <fstream>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

Recording MakeRecording() {
  Recording recording;
  recording.source_format = "test";
  recording.device = "unit test glasses";
  Camera camera = Camera::Pinhole(1280, 960, 700, 701, 639.5, 479.5);
  camera.model = CameraModelType::kOpenCvFisheye;
  camera.distortion = {0.1, -0.02, 0.003, -0.0004};
  recording.scene_camera = camera;
  recording.scene_video.width = 1280;
  recording.scene_video.height = 960;
  for (int i = 0; i < 50; ++i) {
    GazeSample sample;
    sample.timestamp_ns = 1'000'000'000'000 + int64_t{33'333'333} * i;
    sample.valid = i % 7 != 3;
    if (sample.valid) sample.gaze_px = {640.125 + i, 480.5 - 0.25 * i};
    if (i % 2 == 0) {
      EyeSample left;
      left.valid = sample.valid;
      left.pupil_diameter_mm = 3.25;
      left.gaze_direction = Eigen::Vector3d(0, 0.1, 0.995).normalized();
      sample.left = left;
    }
    recording.gaze.push_back(sample);
  }
  for (int i = 0; i < 24; ++i) recording.scene_video.frame_timestamps_ns.push_back(1'000'000'000'000 + int64_t{41'666'667} * i);
  ExtraStream imu{"imu", {"gyro_x_deg_s", "accel_z_m_s2"}, {1, 2, 3}, {0.5, 9.8, NAN, 9.7, 0.25, 9.81}};
  recording.streams.push_back(imu);
  recording.events.push_back({"blink", 1'000'100'000'000, 1'000'200'000'000, "b, 1"});
  recording.metadata["recording_id"] = "abc";
  return recording;
}

TEST(NeutralRecording, SingleFileWritersWriteWhatTheRecordingWriterWrites) {
  testing::TempDir dir;
  const Recording recording = MakeRecording();
  ASSERT_TRUE(WriteNeutralRecording(recording, dir / "rec").ok());
  ASSERT_TRUE(WriteGazeCsv(recording.gaze, dir / "gaze.csv").ok());
  ASSERT_TRUE(WriteSceneTimestampsCsv(recording.scene_video.frame_timestamps_ns, dir / "frames.csv").ok());
  EXPECT_EQ(testing::ReadTextFile(dir / "gaze.csv"), testing::ReadTextFile(dir / "rec" / kGazeCsvFileName));
  EXPECT_EQ(testing::ReadTextFile(dir / "frames.csv"),
            testing::ReadTextFile(dir / "rec" / kSceneTimestampsCsvFileName));
}

TEST(NeutralRecording, RoundTripKeepsEverything) {
  testing::TempDir dir;
  const Recording original = MakeRecording();
  ASSERT_TRUE(WriteNeutralRecording(original, dir / "rec").ok());
  EXPECT_TRUE(IsNeutralRecording(dir / "rec"));
  const auto read = ReadNeutralRecording(dir / "rec");
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->source_format, "test");
  EXPECT_EQ(read->device, "unit test glasses");
  ASSERT_EQ(read->gaze.size(), original.gaze.size());
  for (size_t i = 0; i < original.gaze.size(); ++i) {
    EXPECT_EQ(read->gaze[i].timestamp_ns, original.gaze[i].timestamp_ns);
    EXPECT_EQ(read->gaze[i].valid, original.gaze[i].valid);
    if (original.gaze[i].valid) EXPECT_EQ(read->gaze[i].gaze_px, original.gaze[i].gaze_px);
    EXPECT_EQ(read->gaze[i].left.has_value(), original.gaze[i].left.has_value());
    EXPECT_FALSE(read->gaze[i].right.has_value());
  }
  EXPECT_DOUBLE_EQ(read->gaze[0].left->pupil_diameter_mm, 3.25);
  EXPECT_LT((*read->gaze[0].left->gaze_direction - *original.gaze[0].left->gaze_direction).norm(), 1e-15);
  EXPECT_EQ(read->scene_video.frame_timestamps_ns, original.scene_video.frame_timestamps_ns);
  ASSERT_TRUE(read->scene_camera.has_value());
  EXPECT_EQ(read->scene_camera->model, CameraModelType::kOpenCvFisheye);
  EXPECT_EQ(read->scene_camera->distortion, original.scene_camera->distortion);
  EXPECT_EQ(read->scene_video.width, 1280);
  EXPECT_EQ(read->scene_video.height, 960);
  ASSERT_EQ(read->streams.size(), 1u);
  EXPECT_EQ(read->streams[0].columns, original.streams[0].columns);
  EXPECT_TRUE(std::isnan(read->streams[0].values[2]));
  EXPECT_DOUBLE_EQ(read->streams[0].values[5], 9.81);
  ASSERT_EQ(read->events.size(), 1u);
  EXPECT_EQ(read->events[0].label, "b, 1");
  EXPECT_EQ(read->metadata.at("recording_id"), "abc");
}

TEST(NeutralRecording, RefusesToOverwriteAndLeavesNoPartialDirectory) {
  testing::TempDir dir;
  ASSERT_TRUE(WriteNeutralRecording(MakeRecording(), dir / "rec").ok());
  EXPECT_EQ(WriteNeutralRecording(MakeRecording(), dir / "rec").code(), absl::StatusCode::kAlreadyExists);
  Recording bad = MakeRecording();
  bad.gaze[5].timestamp_ns = 0;  // goes back in time: rejected before anything is written
  EXPECT_FALSE(WriteNeutralRecording(bad, dir / "bad").ok());
  Recording missing_video = MakeRecording();
  missing_video.scene_video.video_path = dir / "nope.mp4";
  EXPECT_FALSE(WriteNeutralRecording(missing_video, dir / "novideo").ok());
  int entries = 0;
  for (const auto& entry : fs::directory_iterator(dir.path())) {
    EXPECT_EQ(entry.path().filename(), "rec");
    ++entries;
  }
  EXPECT_EQ(entries, 1);
}

class CorruptedNeutralRecording : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_TRUE(WriteNeutralRecording(MakeRecording(), dir_ / "rec").ok()); }
  // Replaces line `line_index` (0 = header) of gaze.csv.
  void ReplaceGazeLine(int line_index, const std::string& text) {
    std::string content = testing::ReadTextFile(dir_ / "rec" / "gaze.csv");
    std::vector<std::string> lines;
    std::stringstream stream(content);
    for (std::string line; std::getline(stream, line);) lines.push_back(line);
    // Replace the leading fields, keep the per-eye columns after them.
    const size_t kept = line_index == 0 ? std::string::npos : NthComma(lines[line_index], 4);
    lines[line_index] = text + (kept == std::string::npos ? "" : lines[line_index].substr(kept));
    std::string joined;
    for (const auto& line : lines) joined += line + "\n";
    testing::WriteTextFile(dir_ / "rec" / "gaze.csv", joined);
  }
  static size_t NthComma(const std::string& line, int n) {
    size_t position = 0;
    for (int i = 0; i < n; ++i) {
      position = line.find(',', position + (i > 0));
      if (position == std::string::npos) return position;
    }
    return position;
  }
  absl::Status Read() { return ReadNeutralRecording(dir_ / "rec").status(); }
  testing::TempDir dir_;
};

TEST_F(CorruptedNeutralRecording, NaNGazeInValidSampleNamesLineAndColumn) {
  ReplaceGazeLine(3, "1000066666666,nan,480,1");
  const absl::Status status = Read();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(status.message()), HasSubstr("gaze.csv:4"));
  EXPECT_THAT(std::string(status.message()), HasSubstr("x_px"));
}

TEST_F(CorruptedNeutralRecording, NonMonotonicTimestampNamesLine) {
  ReplaceGazeLine(10, "5,600,400,1");
  const absl::Status status = Read();
  EXPECT_THAT(std::string(status.message()), HasSubstr("gaze.csv:11"));
  EXPECT_THAT(std::string(status.message()), HasSubstr("timestamp_ns"));
}

TEST_F(CorruptedNeutralRecording, MissingColumnIsNamed) {
  ReplaceGazeLine(0, "timestamp_ns,x_px,valid");
  const absl::Status status = Read();
  EXPECT_THAT(std::string(status.message()), HasSubstr("gaze.csv"));
  EXPECT_THAT(std::string(status.message()), HasSubstr("y_px"));
}

TEST_F(CorruptedNeutralRecording, GarbledNumberNamesLineAndColumn) {
  ReplaceGazeLine(2, "1000033333333,6x0,480,1");
  EXPECT_THAT(std::string(Read().message()), HasSubstr("gaze.csv:3: column 'x_px': '6x0' is not a number"));
}

TEST_F(CorruptedNeutralRecording, GarbledMetadataAndWrongTypesAreErrors) {
  testing::WriteTextFile(dir_ / "rec" / "recording.json", "{\"format\": \"attention3d.recording\", ");
  EXPECT_THAT(std::string(Read().message()), HasSubstr("recording.json: not valid JSON"));
  testing::WriteTextFile(dir_ / "rec" / "recording.json",
                         R"({"format":"attention3d.recording","version":1,"scene_camera":{"model":"pinhole","width":"wide"}})");
  const absl::Status status = Read();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(status.message()), HasSubstr("recording.json"));
  testing::WriteTextFile(dir_ / "rec" / "recording.json", R"({"format":"attention3d.recording","version":7})");
  EXPECT_THAT(std::string(Read().message()), HasSubstr("'version' is 7"));
}

TEST_F(CorruptedNeutralRecording, SceneTimestampsMustIncrease) {
  testing::WriteTextFile(dir_ / "rec" / "scene_timestamps.csv", "frame_index,timestamp_ns\n0,10\n1,10\n");
  EXPECT_THAT(std::string(Read().message()), HasSubstr("scene_timestamps.csv:3"));
}

}  // namespace
}  // namespace a3d

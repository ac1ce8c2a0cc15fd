// No real Glasses 3 recording is available, so these tests write one in the documented layout
// (Tobii Pro Glasses 3 developer guide, as read by dcnieho/glassesTools importing/tobii_G3.py).
#include <algorithm>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/importers/importer.h"
#include "core/importers/importer_test_util.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

constexpr int kSamples = 50;  // 1 s at 50 Hz; every 10th sample (index 9, 19, ...) lost

std::string GazeLine(int i) {
  const double t = i * 0.02;
  if (i % 10 == 9) return absl::StrFormat(R"({"type":"gaze","timestamp":%.3f,"data":{}})", t);
  const double x = 0.25 + 0.01 * i;
  return absl::StrFormat(
      R"({"type":"gaze","timestamp":%.3f,"data":{"gaze2d":[%.4f,0.6],"gaze3d":[12.5,-40.0,650.0],)"
      R"("eyeleft":{"gazeorigin":[31.2,-8.1,-22.0],"gazedirection":[-0.05,0.06,0.997],)"
      R"("pupildiameter":3.25},"eyeright":{}}})",
      t, x);
}

std::string GazeData() {
  std::string text;
  for (int i = 0; i < kSamples; ++i) absl::StrAppend(&text, GazeLine(i), "\n");
  return text;
}

std::string ImuData() {
  std::string text;
  for (int i = 0; i < 100; ++i) {
    absl::StrAppend(&text,
                    absl::StrFormat(R"({"type":"imu","timestamp":%.3f,"data":{)"
                                    R"("accelerometer":[0.1,-9.8,0.3],)"
                                    R"("gyroscope":[1.5,-0.5,0.25]}})",
                                    i * 0.01),
                    "\n");
    if (i % 10 == 0) {
      absl::StrAppend(&text,
                      absl::StrFormat(R"({"type":"imu","timestamp":%.3f,"data":{)"
                                      R"("magnetometer":[20.0,-5.0,40.0]}})",
                                      i * 0.01 + 0.005),
                      "\n");
    }
  }
  return text;
}

constexpr char kRecordingG3[] = R"({
  "uuid": "5c0f6a6e-2f0e-4c5b-9a8f-0d3f9d2b1a11", "name": "Test recording",
  "created": "2023-05-04T10:11:12.345Z", "duration": 1.0, "meta-folder": "meta",
  "gaze": {"file": "gazedata.gz", "samples": 50, "valid-samples": 45},
  "imu": {"file": "imudata.gz"}, "events": {"file": "eventdata.gz"},
  "scenecamera": {"file": "scenevideo.mp4", "camera-calibration": {
    "position": [0.0, 0.0, 0.0], "rotation": [[1,0,0],[0,1,0],[0,0,1]],
    "focal-length": [912.5, 911.8], "skew": 0.0, "principal-point": [958.3, 539.2],
    "radial-distortion": [0.08, -0.21, 0.12], "tangential-distortion": [0.0004, -0.0002],
    "resolution": [1920, 1080]}}
})";

// A Glasses 3 recording folder; the scene video is made only when asked (needs ffmpeg).
class G3Folder {
 public:
  G3Folder() {
    testing::WriteTextFile(dir_ / "recording.g3", kRecordingG3);
    testing::WriteGzipFile(dir_ / "gazedata.gz", GazeData());
    testing::WriteGzipFile(dir_ / "imudata.gz", ImuData());
    testing::WriteGzipFile(
        dir_ / "eventdata.gz",
        "{\"type\":\"syncport\",\"timestamp\":0.5,\"data\":{\"direction\":\"in\",\"value\":1}}\n"
        "{\"type\":\"event\",\"timestamp\":0.25,\"data\":{\"tag\":\"start\",\"object\":null}}\n");
    testing::WriteTextFile(dir_ / "meta" / "participant", R"({"name":"P01"})");
    testing::WriteTextFile(dir_ / "meta" / "HuSerial", "TG03B-080200004381\n");
  }
  bool MakeVideo() { return testing::MakeTestVideo(dir_ / "scenevideo.mp4", 192, 108, 25, 25); }
  void ReplaceGazeLine(int record, const std::string& line) {
    testing::WriteGzipFile(dir_ / "gazedata.gz", testing::ReplaceLine(GazeData(), record, line));
  }
  const fs::path& path() const { return dir_.path(); }
  fs::path operator/(const char* name) const { return dir_.path() / name; }

 private:
  testing::TempDir dir_;
};

TEST(TobiiGlasses3Test, ImportsGazeEyesStreamsEventsAndMetadata) {
  G3Folder folder;
  auto recording = ImportTobiiGlasses3(folder.path(), ImportOptions());
  ASSERT_TRUE(recording.ok()) << recording.status();
  EXPECT_EQ(recording->source_format, "tobii_g3");
  ASSERT_EQ(recording->gaze.size(), 50u);
  EXPECT_EQ(testing::CountValidGaze(*recording), 45);
  EXPECT_EQ(recording->gaze[1].timestamp_ns, 20000000);
  EXPECT_EQ(recording->gaze.back().timestamp_ns, 980000000);
  // No video: the G3 scene image, 1920x1080.
  EXPECT_NEAR(recording->gaze[0].gaze_px.x(), 0.25 * 1920 - 0.5, 1e-9);
  EXPECT_NEAR(recording->gaze[0].gaze_px.y(), 0.6 * 1080 - 0.5, 1e-9);
  EXPECT_FALSE(recording->gaze[9].valid);
  EXPECT_TRUE(recording->gaze[9].gaze_px.array().isNaN().all());
  ASSERT_TRUE(recording->gaze[0].left && recording->gaze[0].right);
  EXPECT_TRUE(recording->gaze[0].left->valid);
  EXPECT_DOUBLE_EQ(recording->gaze[0].left->pupil_diameter_mm, 3.25);
  EXPECT_DOUBLE_EQ(recording->gaze[0].left->gaze_origin_mm->x(), 31.2);
  EXPECT_FALSE(recording->gaze[0].right->valid);  // "eyeright":{}
  const ExtraStream* accel = testing::FindStream(*recording, "accelerometer");
  const ExtraStream* magnet = testing::FindStream(*recording, "magnetometer");
  ASSERT_TRUE(accel && magnet && testing::FindStream(*recording, "gyroscope") &&
              testing::FindStream(*recording, "gaze_point_3d"));
  EXPECT_EQ(accel->timestamps_ns.size(), 100u);
  EXPECT_EQ(magnet->timestamps_ns.size(), 10u);
  EXPECT_EQ(testing::FindStream(*recording, "gaze_point_3d")->timestamps_ns.size(), 45u);
  ASSERT_EQ(recording->events.size(), 2u);  // sorted by time
  EXPECT_EQ(recording->events[0].kind, "marker");
  EXPECT_EQ(recording->events[0].label, "start");
  EXPECT_EQ(recording->events[1].label, "in 1");
  EXPECT_EQ(recording->metadata.at("name"), "Test recording");
  EXPECT_EQ(recording->metadata.at("participant_name"), "P01");
  EXPECT_EQ(recording->device, "Tobii Pro Glasses 3 TG03B-080200004381");
  EXPECT_EQ(recording->metadata.at("scene_camera_source"), "device");
  EXPECT_DOUBLE_EQ(recording->scene_camera->fx, 912.5);
  EXPECT_DOUBLE_EQ(recording->scene_camera->distortion[4], 0.12);  // k3 after p1 p2
  EXPECT_TRUE(ValidateRecording(*recording).ok());
}

TEST(TobiiGlasses3Test, UsesTheSceneVideoForSizeAndFrames) {
  G3Folder folder;
  if (!folder.MakeVideo()) GTEST_SKIP() << "ffmpeg not installed";
  auto recording = ImportTobiiGlasses3(folder.path(), ImportOptions());
  ASSERT_TRUE(recording.ok()) << recording.status();
  EXPECT_EQ(recording->scene_video.video_path, folder / "scenevideo.mp4");
  const auto& frames = recording->scene_video.frame_timestamps_ns;
  ASSERT_EQ(frames.size(), 25u);
  EXPECT_EQ(frames[0], 0);
  EXPECT_EQ(frames[24], 960000000);
  EXPECT_NEAR(recording->gaze[0].gaze_px.x(), 0.25 * 192 - 0.5, 1e-9);
  EXPECT_EQ(recording->scene_camera->width, 192);  // calibration rescaled to the video
  EXPECT_NEAR(recording->scene_camera->fx, 912.5 / 10, 1e-9);
}

TEST(TobiiGlasses3Test, NoCameraWithoutCalibrationButTheImageSizeIsKnown) {
  G3Folder folder;
  fs::remove(folder / "recording.g3");
  auto recording = ImportTobiiGlasses3(folder.path(), ImportOptions());
  ASSERT_TRUE(recording.ok()) << recording.status();
  EXPECT_EQ(recording->metadata.at("scene_camera_source"), "none");
  EXPECT_FALSE(recording->scene_camera.has_value());
  EXPECT_EQ(recording->scene_video.width, 1920);
  EXPECT_EQ(recording->scene_video.height, 1080);
}

TEST(TobiiGlasses3CorruptionTest, NaNInAValidSample) {
  G3Folder folder;
  folder.ReplaceGazeLine(5, R"({"type":"gaze","timestamp":0.080,"data":{"gaze2d":[NaN,0.6]}})");
  auto recording = ImportTobiiGlasses3(folder.path(), ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(recording.status().message(),
              HasSubstr("gazedata.gz: record 5: field data.gaze2d is NaN"));
}

TEST(TobiiGlasses3CorruptionTest, GarbledLine) {
  G3Folder folder;
  folder.ReplaceGazeLine(3, R"({"type":"gaze","timestamp":0.04,"data":{"gaze2d":[0.3,)");
  auto recording = ImportTobiiGlasses3(folder.path(), ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(recording.status().message(), HasSubstr("gazedata.gz: record 3: invalid JSON"));
}

TEST(TobiiGlasses3CorruptionTest, SwappedTimestamps) {
  G3Folder folder;
  std::string text = testing::ReplaceLine(GazeData(), 4, GazeLine(4));
  text = testing::ReplaceLine(text, 5, GazeLine(3));
  testing::WriteGzipFile(folder / "gazedata.gz", text);
  auto recording = ImportTobiiGlasses3(folder.path(), ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(recording.status().message(),
              HasSubstr("gazedata.gz: record 5: timestamp 0.06 is earlier than the previous 0.08"));
}

TEST(TobiiGlasses3CorruptionTest, TruncatedGzip) {
  G3Folder folder;
  testing::TruncateFile(folder / "imudata.gz", 0.5);
  auto recording = ImportTobiiGlasses3(folder.path(), ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(recording.status().message(), HasSubstr("imudata.gz"));
}

TEST(TobiiGlasses3CorruptionTest, TruncatedVideo) {
  G3Folder folder;
  if (!folder.MakeVideo()) GTEST_SKIP() << "ffmpeg not installed";
  testing::TruncateFile(folder / "scenevideo.mp4", 0.6);
  auto recording = ImportTobiiGlasses3(folder.path(), ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(recording.status().message(), HasSubstr("scenevideo.mp4"));
}

TEST(TobiiGlasses3CorruptionTest, MalformedCalibration) {
  G3Folder folder;
  std::string info = kRecordingG3;
  info.replace(info.find("[912.5, 911.8]"), 14, "[912.5]");
  testing::WriteTextFile(folder / "recording.g3", info);
  auto recording = ImportTobiiGlasses3(folder.path(), ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(recording.status().message(),
              HasSubstr("recording.g3: field scenecamera.camera-calibration.focal-length: "
                        "expected 2 numbers"));
}

TEST(TobiiGlasses3CorruptionTest, MissingGazeFile) {
  G3Folder folder;
  fs::remove(folder / "gazedata.gz");
  auto recording = ImportTobiiGlasses3(folder.path(), ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(recording.status().message(), HasSubstr("gazedata.gz"));
}

}  // namespace
}  // namespace a3d

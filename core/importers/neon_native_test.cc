#include <cmath>
#include <cstring>
#include <fstream>

#include "core/capture/recording_summary.h"
#include "core/importers/detect.h"
#include "core/importers/importer.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

constexpr char kNeonDemo[] = "etg/neon_demo";

TEST(NeonNative, ReadsTheRealDemoRecording) {
  A3D_REQUIRE_SHARED_DATA(dir, kNeonDemo);
  EXPECT_EQ(*DetectRecordingFormat(dir), "neon");
  const auto recording = ImportNeonNative(dir, {});
  ASSERT_TRUE(recording.ok()) << recording.status();
  EXPECT_EQ(recording->source_format, "neon");
  EXPECT_THAT(recording->device, HasSubstr("578846"));
  // gaze_200hz.raw: 14304 bytes = 1788 samples of 2 float32; worn is 255 throughout.
  ASSERT_EQ(recording->gaze.size(), 1788u);
  EXPECT_EQ(recording->gaze.front().timestamp_ns, 1760676790465965534);
  EXPECT_EQ(recording->gaze.back().timestamp_ns, 1760676799429223534);
  const RecordingSummary summary = SummarizeRecording(*recording, std::nullopt);
  EXPECT_EQ(summary.gaze.valid, 1788);
  EXPECT_EQ(summary.gaze.invalid, 0);
  EXPECT_NEAR(summary.gaze.timing.duration_s, 8.963258, 1e-6);
  EXPECT_NEAR(summary.gaze.timing.rate_hz, 200.0, 1e-6);
  // eye_state carries the same timestamps: every sample gets per-eye data.
  EXPECT_EQ(summary.gaze.with_left_eye, 1788);
  EXPECT_NEAR(recording->gaze[0].left->pupil_diameter_mm, 3.25578, 1e-4);
  EXPECT_NEAR(recording->gaze[0].right->pupil_diameter_mm, 3.37704, 1e-4);
  // 292 scene frames at 30 Hz; the scene video itself is not part of the sample.
  EXPECT_EQ(summary.scene_frames.count, 292);
  EXPECT_NEAR(summary.scene_frames.rate_hz, 1e9 / 33342000.0, 1e-6);
  EXPECT_TRUE(recording->scene_video.video_path.empty());
  // calibration.bin: 1600x1200 scene camera, OpenCV rational model.
  ASSERT_TRUE(recording->scene_camera.has_value());
  EXPECT_EQ(recording->scene_camera->width, 1600);
  EXPECT_NEAR(recording->scene_camera->fx, 888.4111324478924, 1e-9);
  EXPECT_NEAR(recording->scene_camera->cy, 618.6382715124727, 1e-9);
  ASSERT_EQ(recording->scene_camera->distortion.size(), 8u);
  EXPECT_NEAR(recording->scene_camera->distortion[0], -0.1301920323139796, 1e-12);
  // 969 IMU samples; 2 blinks, 23 fixations, 22 saccades, 2 markers.
  ASSERT_EQ(recording->streams.size(), 1u);
  EXPECT_EQ(recording->streams[0].timestamps_ns.size(), 969u);
  EXPECT_EQ(summary.event_counts.at("blink"), 2);
  EXPECT_EQ(summary.event_counts.at("fixation"), 23);
  EXPECT_EQ(summary.event_counts.at("saccade"), 22);
  EXPECT_EQ(summary.event_counts.at("marker"), 2);
  EXPECT_EQ(recording->metadata.at("duration_ns"), "12443000000");
}

class CorruptedNeon : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto source = testing::SharedData(kNeonDemo);
    if (!source) GTEST_SKIP() << "shared data '" << kNeonDemo << "' not present; skipping";
    testing::CopyTree(*source, copy_.path());
  }
  fs::path File(const char* name) const { return copy_.path() / name; }
  void Truncate(const char* name, size_t bytes) { fs::resize_file(File(name), bytes); }
  void FlipByte(const char* name, std::streamoff offset) {
    std::fstream file(File(name), std::ios::in | std::ios::out | std::ios::binary);
    file.seekg(offset);
    const char byte = static_cast<char>(file.get() ^ 0x5a);
    file.seekp(offset);
    file.put(byte);
  }
  std::string Message() {
    const auto result = ImportNeonNative(copy_.path(), {});
    EXPECT_FALSE(result.ok());
    return std::string(result.status().message());
  }
  absl::StatusCode Code() { return ImportNeonNative(copy_.path(), {}).status().code(); }
  testing::TempDir copy_;
};

TEST_F(CorruptedNeon, TruncatedFileIsCaughtByTheManifest) {
  // imu ps1.raw is listed in manifest.json (gaze_200hz.raw, added by Pupil Cloud, is not).
  Truncate("imu ps1.raw", 7000);
  EXPECT_EQ(Code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(Message(), HasSubstr("imu ps1.raw: 7000 bytes, manifest.json says 46512"));
}

TEST_F(CorruptedNeon, TruncatedFileWithoutManifestIsNotAWholeRecordCount) {
  fs::remove(File("manifest.json"));
  Truncate("gaze_200hz.raw", 7003);
  EXPECT_THAT(Message(), HasSubstr("gaze_200hz.raw: 7003 bytes is not a whole number of 8-byte records"));
  Truncate("gaze_200hz.raw", 7000);
  EXPECT_THAT(Message(), HasSubstr("gaze_200hz.raw: 875 records but gaze_200hz.time has 1788"));
}

TEST_F(CorruptedNeon, NaNGazeNamesRecordAndField) {
  fs::remove(File("manifest.json"));
  std::fstream file(File("gaze_200hz.raw"), std::ios::in | std::ios::out | std::ios::binary);
  const float nan = std::nanf("");
  file.seekp(17 * 8 + 4);  // record 17, field y
  file.write(reinterpret_cast<const char*>(&nan), sizeof(nan));
  file.close();
  EXPECT_THAT(Message(), HasSubstr("gaze_200hz.raw: record 17: field y is NaN"));
}

TEST_F(CorruptedNeon, NonMonotonicTimestampsNameTheRecord) {
  fs::remove(File("manifest.json"));
  std::fstream file(File("gaze_200hz.time"), std::ios::in | std::ios::out | std::ios::binary);
  const int64_t early = 1;
  file.seekp(100 * 8);
  file.write(reinterpret_cast<const char*>(&early), sizeof(early));
  file.close();
  EXPECT_THAT(Message(), HasSubstr("gaze_200hz.time: record 100: timestamp 1 ns is earlier than the previous"));
}

TEST_F(CorruptedNeon, GarbledJsonAndDamagedCalibration) {
  fs::remove(File("manifest.json"));
  testing::WriteTextFile(File("info.json"), "{\"recording_id\": ");
  EXPECT_THAT(Message(), HasSubstr("info.json: not a JSON object"));
  testing::WriteTextFile(File("info.json"), "{}");
  FlipByte("calibration.bin", 20);
  EXPECT_THAT(Message(), HasSubstr("calibration.bin: CRC-32 mismatch"));
}

TEST_F(CorruptedNeon, ManifestCrcCatchesChangedBytes) {
  FlipByte("imu ps1.raw", 100);
  EXPECT_THAT(Message(), HasSubstr("imu ps1.raw: CRC-32"));
}

}  // namespace
}  // namespace a3d

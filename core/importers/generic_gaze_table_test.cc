#include <algorithm>

#include "absl/strings/str_cat.h"
#include "core/importers/importer.h"
#include "core/importers/importer_test_util.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

constexpr char kSample[] = "etg/tobii_g2_mobilegazemapping";

ImportOptions WithCamera(int width = 640, int height = 480) {
  ImportOptions options;
  options.scene_camera =
      Camera::Pinhole(width, height, 500, 500, (width - 1) / 2.0, (height - 1) / 2.0);
  return options;
}

TEST(GenericGazeTableTest, ImportsTheMobileGazeMappingSample) {
  A3D_REQUIRE_SHARED_DATA(sample, kSample);
  auto recording = ImportGenericGazeTable(sample / "gazeData_world.tsv", ImportOptions());
  ASSERT_TRUE(recording.ok()) << recording.status();
  EXPECT_EQ(recording->source_format, "generic_table");
  ASSERT_EQ(recording->gaze.size(), 100u);
  EXPECT_EQ(testing::CountValidGaze(*recording), 100);
  // timestamp is in ms (92458.2450 ... 94437.7540): 1.98 s.
  EXPECT_EQ(recording->gaze.front().timestamp_ns, 92458245000);
  EXPECT_EQ(recording->gaze.back().timestamp_ns - recording->gaze.front().timestamp_ns, 1979509000);
  EXPECT_EQ(recording->metadata.at("timestamp_unit"), "ms");
  EXPECT_EQ(recording->metadata.at("timestamp_unit_source"), "default");
  // Top-left origin (mobileGazeMapping writes Tobii's gp as is, flips Pupil's norm_pos).
  EXPECT_NEAR(recording->gaze.front().gaze_px.x(), 0.5098 * 1920 - 0.5, 1e-9);
  EXPECT_NEAR(recording->gaze.front().gaze_px.y(), 0.0529 * 1080 - 0.5, 1e-9);
  EXPECT_EQ(recording->scene_video.video_path, sample / "worldCamera.mp4");
  const auto& frames = recording->scene_video.frame_timestamps_ns;
  ASSERT_EQ(frames.size(), 50u);
  EXPECT_EQ(frames[0], 92458245000);  // first row of frame 0
  EXPECT_EQ(frames[1], 92498235000);  // first row of frame 1
  EXPECT_FALSE(recording->scene_camera.has_value());  // the sample has no calibration
  EXPECT_EQ(recording->scene_video.width, 1920);
  EXPECT_EQ(recording->scene_video.height, 1080);
  EXPECT_EQ(recording->metadata.at("scene_camera_source"), "none");
  EXPECT_TRUE(ValidateRecording(*recording).ok());
}

TEST(GenericGazeTableTest, ColumnVariantsUnitSuffixAndBottomOrigin) {
  testing::TempDir dir;
  testing::WriteTextFile(dir / "gaze.csv",
                         "Time_s,Frame,conf,x_norm,y_norm\n"
                         "1.5,0,0.9,0.5,0.25\n"
                         "1.52,0,0.2,,\n"
                         "1.54,1,0.9,0.6,0.3\n");
  ImportOptions options = WithCamera();
  options.y_origin = NormalizedYOrigin::kBottom;
  auto recording = ImportGenericGazeTable(dir / "gaze.csv", options);
  ASSERT_TRUE(recording.ok()) << recording.status();
  ASSERT_EQ(recording->gaze.size(), 3u);
  EXPECT_EQ(recording->gaze[2].timestamp_ns, 1540000000);
  EXPECT_EQ(recording->metadata.at("timestamp_unit_source"), "column name");
  EXPECT_FALSE(recording->gaze[1].valid);  // confidence 0.2 < 0.6, blank position
  EXPECT_NEAR(recording->gaze[0].gaze_px.y(), 0.75 * 480 - 0.5, 1e-9);
  EXPECT_EQ(recording->scene_video.frame_timestamps_ns.size(), 2u);
  EXPECT_TRUE(recording->scene_video.video_path.empty());
}

TEST(GenericGazeTableTest, TimestampUnitFromOptionsWins) {
  testing::TempDir dir;
  testing::WriteTextFile(dir / "gaze.tsv", "timestamp_ms\tnorm_pos_x\tnorm_pos_y\n7\t0.5\t0.5\n");
  ImportOptions options = WithCamera();
  options.timestamp_unit = TimestampUnit::kMicroseconds;
  options.timestamp_unit_set = true;
  auto recording = ImportGenericGazeTable(dir / "gaze.tsv", options);
  ASSERT_TRUE(recording.ok()) << recording.status();
  EXPECT_EQ(recording->gaze[0].timestamp_ns, 7000);
  EXPECT_TRUE(recording->gaze[0].valid);  // no confidence column: finite = valid
}

TEST(GenericGazeTableTest, UnknownResolutionIsAFailedPrecondition) {
  testing::TempDir dir;
  testing::WriteTextFile(dir / "gaze.csv", "timestamp,norm_pos_x,norm_pos_y\n1,0.5,0.5\n");
  auto recording = ImportGenericGazeTable(dir / "gaze.csv", ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(recording.status().message(), HasSubstr("scene image size is unknown"));
}

TEST(GenericGazeTableCorruptionTest, MissingColumn) {
  testing::TempDir dir;
  testing::WriteTextFile(dir / "gaze.csv", "timestamp,frame_idx,norm_pos_x\n1,0,0.5\n");
  auto recording = ImportGenericGazeTable(dir / "gaze.csv", WithCamera());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(recording.status().message(), HasSubstr("gaze.csv: missing column 'norm_pos_y'"));
  EXPECT_THAT(recording.status().message(),
              HasSubstr("columns present: timestamp, frame_idx, norm_pos_x"));
}

// Copies of the real sample with one row changed.
class GenericSampleCopy {
 public:
  explicit GenericSampleCopy(const fs::path& sample) {
    testing::CopyTree(sample, dir_.path());
    text_ = testing::ReadTextFile(table());
  }
  fs::path table() const { return dir_ / "gazeData_world.tsv"; }
  void ReplaceLine(int line, absl::string_view text) {
    testing::WriteTextFile(table(), testing::ReplaceLine(text_, line, text));
  }
  const fs::path& dir() const { return dir_.path(); }

 private:
  testing::TempDir dir_;
  std::string text_;
};

TEST(GenericGazeTableCorruptionTest, SwappedTimestamps) {
  A3D_REQUIRE_SHARED_DATA(sample, kSample);
  GenericSampleCopy copy(sample);
  copy.ReplaceLine(4, "92478.2000\t1\t1.0000\t0.5111\t0.0540");  // before line 3's 92478.2440
  auto recording = ImportGenericGazeTable(copy.table(), ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(recording.status().message(),
              HasSubstr("gazeData_world.tsv:4: timestamp 92478.2 is earlier than the previous "
                        "92478.244"));
}

TEST(GenericGazeTableCorruptionTest, NaNInAValidRow) {
  A3D_REQUIRE_SHARED_DATA(sample, kSample);
  GenericSampleCopy copy(sample);
  copy.ReplaceLine(5, "92518.2340\t1\t1.0000\tnan\t0.0812");
  auto recording = ImportGenericGazeTable(copy.table(), ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(recording.status().message(),
              HasSubstr("gazeData_world.tsv:5: field norm_pos_x is NaN"));
}

TEST(GenericGazeTableCorruptionTest, FrameIndexBeyondTheVideo) {
  A3D_REQUIRE_SHARED_DATA(sample, kSample);
  GenericSampleCopy copy(sample);
  copy.ReplaceLine(101, "94437.7540\t60\t1.0000\t0.4925\t0.1556");
  auto recording = ImportGenericGazeTable(copy.table(), ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(recording.status().message(),
              HasSubstr("gazeData_world.tsv:101: frame_idx 60 is beyond the scene video's 50 "
                        "frames"));
}

TEST(GenericGazeTableCorruptionTest, TruncatedVideo) {
  A3D_REQUIRE_SHARED_DATA(sample, kSample);
  GenericSampleCopy copy(sample);
  testing::TruncateFile(copy.dir() / "worldCamera.mp4", 0.6);
  auto recording = ImportGenericGazeTable(copy.table(), ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(recording.status().message(), HasSubstr("worldCamera.mp4"));
}

}  // namespace
}  // namespace a3d

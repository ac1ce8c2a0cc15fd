// No Pupil Cloud export is among the shared samples, so these tests write exports in the
// documented layout (pupil-labs/pupil-docs, neon/data-collection/data-format). The first
// one converts the real Neon demo recording into that layout, as Pupil Cloud does, and
// checks both importers agree.

#include <fmt/format.h>

#include "core/importers/detect.h"
#include "core/importers/importer.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

constexpr char kGazeHeader[] =
    "section id,recording id,timestamp [ns],gaze x [px],gaze y [px],worn,fixation id,blink id,azimuth [deg],"
    "elevation [deg]\n";
constexpr char kSceneCameraJson[] =
    R"({"camera_matrix": [[888.41, 0.0, 805.10], [0.0, 888.36, 618.64], [0.0, 0.0, 1.0]],
        "dist_coefs": [[-0.1302, 0.1085, 0.0001, -0.0002, 0.0000, 0.1697, 0.0522, 0.0249]],
        "serial_number": "578846", "version": 1})";

std::string GazeRow(int64_t t, double x, double y, int worn) {
  return fmt::format("s,r,{},{},{},{},,,0,0\n", t, x, y, worn);
}

void WriteMinimalExport(const fs::path& dir) {
  std::string gaze = kGazeHeader;
  for (int i = 0; i < 10; ++i) gaze += GazeRow(1000 + 5'000'000 * i, 800 + i, 600 - i, i == 4 ? 0 : 1);
  testing::WriteTextFile(dir / "gaze.csv", gaze);
  testing::WriteTextFile(dir / "world_timestamps.csv",
                         "section id,recording id,timestamp [ns]\ns,r,0\ns,r,33333333\ns,r,66666666\n");
  testing::WriteTextFile(dir / "scene_camera.json", kSceneCameraJson);
  testing::WriteTextFile(dir / "blinks.csv",
                         "section id,recording id,blink id,start timestamp [ns],end timestamp [ns],duration [ms]\n"
                         "s,r,1,20000000,25000000,5\n");
}

TEST(PupilCloudCsv, ReadsAMinimalExport) {
  testing::TempDir dir;
  WriteMinimalExport(dir.path());
  EXPECT_EQ(*DetectRecordingFormat(dir.path()), "pupil_cloud");
  const auto recording = ImportPupilCloudCsv(dir.path(), {});
  ASSERT_TRUE(recording.ok()) << recording.status();
  ASSERT_EQ(recording->gaze.size(), 10u);
  EXPECT_FALSE(recording->gaze[4].valid);  // worn = 0
  EXPECT_TRUE(recording->gaze[5].valid);
  EXPECT_EQ(recording->gaze[5].gaze_px, Eigen::Vector2d(805, 595));
  EXPECT_EQ(recording->scene_video.frame_timestamps_ns.size(), 3u);
  ASSERT_TRUE(recording->scene_camera.has_value());
  EXPECT_EQ(recording->scene_camera->width, 1600);  // Neon default when no video is exported
  EXPECT_DOUBLE_EQ(recording->scene_camera->fx, 888.41);
  EXPECT_EQ(recording->scene_camera->distortion.size(), 8u);
  ASSERT_EQ(recording->events.size(), 1u);
  EXPECT_EQ(recording->events[0].kind, "blink");
}

TEST(PupilCloudCsv, AgreesWithTheNativeImporterOnTheNeonDemo) {
  A3D_REQUIRE_SHARED_DATA(neon_dir, "etg/neon_demo");
  const auto native = ImportNeonNative(neon_dir, {});
  ASSERT_TRUE(native.ok()) << native.status();
  testing::TempDir dir;
  std::string gaze = kGazeHeader;
  for (const GazeSample& s : native->gaze) {
    gaze += GazeRow(s.timestamp_ns, s.gaze_px.x(), s.gaze_px.y(), s.valid ? 1 : 0);
  }
  testing::WriteTextFile(dir / "gaze.csv", gaze);
  std::string frames = "section id,recording id,timestamp [ns]\n";
  for (int64_t t : native->scene_video.frame_timestamps_ns) frames += fmt::format("s,r,{}\n", t);
  testing::WriteTextFile(dir / "world_timestamps.csv", frames);
  const auto exported = ImportPupilCloudCsv(dir.path(), {});
  ASSERT_TRUE(exported.ok()) << exported.status();
  ASSERT_EQ(exported->gaze.size(), native->gaze.size());
  for (size_t i = 0; i < native->gaze.size(); ++i) {
    ASSERT_EQ(exported->gaze[i].timestamp_ns, native->gaze[i].timestamp_ns);
    ASSERT_LT((exported->gaze[i].gaze_px - native->gaze[i].gaze_px).norm(), 1e-3);
  }
  EXPECT_EQ(exported->scene_video.frame_timestamps_ns, native->scene_video.frame_timestamps_ns);
}

TEST(PupilCloudCsv, MissingColumnIsNamedWithTheColumnsPresent) {
  testing::TempDir dir;
  WriteMinimalExport(dir.path());
  testing::WriteTextFile(dir / "gaze.csv", "section id,recording id,timestamp [ns],gaze x [px],worn\ns,r,1,2,1\n");
  const auto result = ImportPupilCloudCsv(dir.path(), {});
  EXPECT_EQ(result.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(result.status().message()), HasSubstr("gaze.csv: missing column 'gaze y [px]'"));
  EXPECT_THAT(std::string(result.status().message()), HasSubstr("columns present: section id"));
}

TEST(PupilCloudCsv, NaNGazeAndBackwardsTimeNameTheLine) {
  testing::TempDir dir;
  WriteMinimalExport(dir.path());
  testing::WriteTextFile(dir / "gaze.csv", std::string(kGazeHeader) + GazeRow(1, 2, 3, 1) + GazeRow(2, NAN, 3, 1));
  EXPECT_THAT(std::string(ImportPupilCloudCsv(dir.path(), {}).status().message()),
              HasSubstr("gaze.csv:3: column 'gaze x [px]' is NaN in a sample marked worn"));
  testing::WriteTextFile(dir / "gaze.csv", std::string(kGazeHeader) + GazeRow(5, 2, 3, 1) + GazeRow(4, 2, 3, 1));
  EXPECT_THAT(std::string(ImportPupilCloudCsv(dir.path(), {}).status().message()),
              HasSubstr("gaze.csv:3: column 'timestamp [ns]': 4 is earlier than the previous 5"));
  // Not worn: NaN coordinates are expected and fine.
  testing::WriteTextFile(dir / "gaze.csv", std::string(kGazeHeader) + GazeRow(5, NAN, NAN, 0));
  EXPECT_TRUE(ImportPupilCloudCsv(dir.path(), {}).ok());
}

TEST(PupilCloudCsv, BadSceneCameraJsonAndMissingFrames) {
  testing::TempDir dir;
  WriteMinimalExport(dir.path());
  testing::WriteTextFile(dir / "scene_camera.json", R"({"camera_matrix": [[1, 0], [0, 1]], "dist_coefs": [[0]]})");
  EXPECT_THAT(std::string(ImportPupilCloudCsv(dir.path(), {}).status().message()),
              HasSubstr("scene_camera.json: key 'camera_matrix' must be 3x3"));
  testing::WriteTextFile(dir / "scene_camera.json", R"({"camera_matrix": "x"})");
  EXPECT_THAT(std::string(ImportPupilCloudCsv(dir.path(), {}).status().message()), HasSubstr("scene_camera.json"));
  fs::remove(dir / "world_timestamps.csv");
  EXPECT_EQ(ImportPupilCloudCsv(dir.path(), {}).status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace a3d

// No real Pupil Player export is available, so these tests write one. The gaze_positions.csv
// header is the one pupil-labs/pupil writes (pupil_src/shared_modules/raw_data_exporter.py,
// Gaze_Positions_Exporter.csv_export_labels).
#include <algorithm>
#include <cstring>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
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

constexpr char kHeader[] =
    "gaze_timestamp,world_index,confidence,norm_pos_x,norm_pos_y,base_data,gaze_point_3d_x,"
    "gaze_point_3d_y,gaze_point_3d_z,eye_center0_3d_x,eye_center0_3d_y,eye_center0_3d_z,"
    "gaze_normal0_x,gaze_normal0_y,gaze_normal0_z,eye_center1_3d_x,eye_center1_3d_y,"
    "eye_center1_3d_z,gaze_normal1_x,gaze_normal1_y,gaze_normal1_z";
constexpr int kRows = 12;    // gaze at 5 Hz from t = 3.0 s; row 5 low confidence; row 7 2D
constexpr int kFrames = 24;  // world frames at 10 Hz from t = 3.0 s

std::string GazeRow(int i) {
  const double t = 3.0 + 0.2 * i;
  const double confidence = i == 5 ? 0.3 : 0.95;
  const std::string base = absl::StrFormat("%.1f,%d,%.2f,%.3f,0.250,%.4f-0 %.4f-1", t, 2 * i,
                                           confidence, 0.4 + 0.01 * i, t, t);
  if (i == 7) return absl::StrCat(base, std::string(15, ','));  // 2D gaze: 3D columns blank
  return absl::StrCat(base, ",12.0,-30.0,500.0,",
                      "-31.5,12.0,-18.0,0.05,-0.03,0.998,",  // eye 0 (right eye)
                      "29.5,11.0,-19.0,0.07,-0.02,0.997");   // eye 1 (left eye)
}

std::string GazeCsv() {
  std::string text = absl::StrCat(kHeader, "\n");
  for (int i = 0; i < kRows; ++i) absl::StrAppend(&text, GazeRow(i), "\n");
  return text;
}

// NumPy .npy v1.0 of a 1-D '<f8' array (header padded to 64 bytes as numpy.save does).
std::string Npy(const std::vector<double>& values) {
  std::string header =
      absl::StrCat("{'descr': '<f8', 'fortran_order': False, 'shape': (", values.size(), ",), }");
  while ((10 + header.size() + 1) % 64 != 0) header.push_back(' ');
  header.push_back('\n');
  std::string bytes = "\x93NUMPY\x01";
  bytes.push_back('\0');
  const uint16_t length = static_cast<uint16_t>(header.size());
  bytes.append(reinterpret_cast<const char*>(&length), 2);
  bytes += header;
  bytes.append(reinterpret_cast<const char*>(values.data()), values.size() * 8);
  return bytes;
}

std::vector<double> WorldTimes() {
  std::vector<double> times;
  for (int k = 0; k < kFrames; ++k) times.push_back(3.0 + 0.1 * k);
  return times;
}

// <recording>/exports/000/ with gaze_positions.csv and world_timestamps.npy.
class PupilExport {
 public:
  PupilExport() : export_dir_(dir_ / "exports" / "000") {
    testing::WriteTextFile(export_dir_ / "gaze_positions.csv", GazeCsv());
    testing::WriteTextFile(export_dir_ / "world_timestamps.npy", Npy(WorldTimes()));
    testing::WriteTextFile(dir_ / "info.player.json",
                           R"({"recording_name":"2023_05_04","recording_uuid":"abc-123",)"
                           R"("recording_software_version":"3.5.1","start_time_synced_s":2.5})");
  }
  const fs::path& export_dir() const { return export_dir_; }
  fs::path gaze_csv() const { return export_dir_ / "gaze_positions.csv"; }
  bool MakeVideo() {
    return testing::MakeTestVideo(export_dir_ / "world.mp4", 128, 72, 10, kFrames);
  }

 private:
  testing::TempDir dir_;
  fs::path export_dir_;
};

ImportOptions WithCamera() {
  ImportOptions options;
  options.scene_camera = Camera::Pinhole(1280, 720, 800, 800, 639.5, 359.5);
  return options;
}

TEST(PupilCoreTest, ImportsAnExportWithACamera) {
  PupilExport pupil;
  auto recording = ImportPupilCoreExport(pupil.export_dir(), WithCamera());
  ASSERT_TRUE(recording.ok()) << recording.status();
  EXPECT_EQ(recording->source_format, "pupil_core");
  ASSERT_EQ(recording->gaze.size(), 12u);
  EXPECT_EQ(testing::CountValidGaze(*recording),
            11);  // confidence 0.3 < 0.6
  EXPECT_EQ(recording->gaze[1].timestamp_ns, 3200000000);
  // norm_pos (0.4, 0.25) from the bottom-left: 0.75 of the height from the top.
  EXPECT_NEAR(recording->gaze[0].gaze_px.x(), 0.4 * 1280 - 0.5, 1e-9);
  EXPECT_NEAR(recording->gaze[0].gaze_px.y(), 0.75 * 720 - 0.5, 1e-9);
  EXPECT_FALSE(recording->gaze[5].valid);
  // Eye 0 is the right eye, eye 1 the left (Pupil's eye ids).
  ASSERT_TRUE(recording->gaze[0].right && recording->gaze[0].left);
  EXPECT_DOUBLE_EQ(recording->gaze[0].right->gaze_origin_mm->x(), -31.5);
  EXPECT_DOUBLE_EQ(recording->gaze[0].left->gaze_direction->z(), 0.997);
  EXPECT_FALSE(recording->gaze[7].left.has_value());  // 2D gaze mapping
  ASSERT_EQ(recording->scene_video.frame_timestamps_ns.size(), 24u);
  EXPECT_EQ(recording->scene_video.frame_timestamps_ns[1], 3100000000);
  EXPECT_EQ(recording->metadata.at("recording_uuid"), "abc-123");
  EXPECT_EQ(recording->metadata.at("scene_camera_source"), "options");
  ASSERT_EQ(recording->streams.size(), 1u);
  EXPECT_EQ(recording->streams[0].name, "gaze_point_3d");
  EXPECT_EQ(recording->streams[0].timestamps_ns.size(), 10u);  // valid rows with 3D data
  EXPECT_TRUE(ValidateRecording(*recording).ok());
}

TEST(PupilCoreTest, AcceptsTheCsvFileAndWorldTimestampsCsv) {
  PupilExport pupil;
  fs::remove(pupil.export_dir() / "world_timestamps.npy");
  std::string csv = "# timestamps [seconds],pts\n";
  for (int k = 0; k < kFrames; ++k) {
    absl::StrAppend(&csv, absl::StrFormat("%f,%d\n", 3.0 + 0.1 * k, k * 512));
  }
  testing::WriteTextFile(pupil.export_dir() / "world_timestamps.csv", csv);
  auto recording = ImportPupilCoreExport(pupil.gaze_csv(), WithCamera());
  ASSERT_TRUE(recording.ok()) << recording.status();
  ASSERT_EQ(recording->scene_video.frame_timestamps_ns.size(), 24u);
  EXPECT_EQ(recording->scene_video.frame_timestamps_ns[23], 5300000000);
}

TEST(PupilCoreTest, UsesTheWorldVideoAndFramesFromWorldIndex) {
  PupilExport pupil;
  if (!pupil.MakeVideo()) GTEST_SKIP() << "ffmpeg not installed";
  fs::remove(pupil.export_dir() / "world_timestamps.npy");
  auto recording = ImportPupilCoreExport(pupil.export_dir(), ImportOptions());
  ASSERT_TRUE(recording.ok()) << recording.status();
  EXPECT_NEAR(recording->gaze[0].gaze_px.x(), 0.4 * 128 - 0.5, 1e-9);
  EXPECT_EQ(recording->metadata.at("scene_camera_source"), "none");
  EXPECT_FALSE(recording->scene_camera.has_value());
  EXPECT_EQ(recording->scene_video.width, 128);
  // Frames 0, 2, 4, ... are referenced by gaze rows; odd ones are interpolated.
  const auto& frames = recording->scene_video.frame_timestamps_ns;
  ASSERT_EQ(frames.size(), 24u);
  EXPECT_EQ(frames[0], 3000000000);
  EXPECT_EQ(frames[1], 3100000000);
  EXPECT_EQ(frames[23], 3000000000 + 2300000000);  // extrapolated at the video's 10 fps
}

TEST(PupilCoreTest, UnknownResolutionIsAFailedPrecondition) {
  PupilExport pupil;
  auto recording = ImportPupilCoreExport(pupil.export_dir(), ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(recording.status().message(), HasSubstr("gaze_positions.csv"));
  EXPECT_THAT(recording.status().message(), HasSubstr("scene image size is unknown"));
  EXPECT_THAT(recording.status().message(), HasSubstr("ImportOptions::scene_camera"));
}

TEST(PupilCoreCorruptionTest, MissingColumn) {
  PupilExport pupil;
  std::string csv = GazeCsv();
  // Drop norm_pos_y from the header and every row (the fifth field).
  std::string out;
  for (absl::string_view line : absl::StrSplit(csv, '\n')) {
    if (line.empty()) continue;
    std::vector<absl::string_view> fields = absl::StrSplit(line, ',');
    fields.erase(fields.begin() + 4);
    absl::StrAppend(&out, absl::StrJoin(fields, ","), "\n");
  }
  testing::WriteTextFile(pupil.gaze_csv(), out);
  auto recording = ImportPupilCoreExport(pupil.export_dir(), WithCamera());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(recording.status().message(),
              HasSubstr("gaze_positions.csv: missing column 'norm_pos_y'"));
  EXPECT_THAT(recording.status().message(),
              HasSubstr("columns present: gaze_timestamp, world_index"));
}

TEST(PupilCoreCorruptionTest, SwappedTimestamps) {
  PupilExport pupil;
  std::string csv = testing::ReplaceLine(GazeCsv(), 3, GazeRow(2));
  csv = testing::ReplaceLine(csv, 4, GazeRow(1));
  testing::WriteTextFile(pupil.gaze_csv(), csv);
  auto recording = ImportPupilCoreExport(pupil.export_dir(), WithCamera());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(
      recording.status().message(),
      HasSubstr("gaze_positions.csv:4: gaze_timestamp 3.2 is earlier than the previous 3.4"));
}

TEST(PupilCoreCorruptionTest, NaNInAConfidentSample) {
  PupilExport pupil;
  std::string row = GazeRow(1);
  row.replace(row.find("0.410"), 5, "nan");
  testing::WriteTextFile(pupil.gaze_csv(), testing::ReplaceLine(GazeCsv(), 3, row));
  auto recording = ImportPupilCoreExport(pupil.export_dir(), WithCamera());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(recording.status().message(),
              HasSubstr("gaze_positions.csv:3: field norm_pos_x is NaN"));
}

TEST(PupilCoreCorruptionTest, TruncatedWorldTimestamps) {
  PupilExport pupil;
  testing::TruncateFile(pupil.export_dir() / "world_timestamps.npy", 0.8);
  auto recording = ImportPupilCoreExport(pupil.export_dir(), WithCamera());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(recording.status().message(), HasSubstr("world_timestamps.npy: truncated"));
}

TEST(PupilCoreCorruptionTest, TruncatedVideo) {
  PupilExport pupil;
  if (!pupil.MakeVideo()) GTEST_SKIP() << "ffmpeg not installed";
  testing::TruncateFile(pupil.export_dir() / "world.mp4", 0.6);
  auto recording = ImportPupilCoreExport(pupil.export_dir(), ImportOptions());
  EXPECT_EQ(recording.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(recording.status().message(), HasSubstr("world.mp4"));
}

}  // namespace
}  // namespace a3d

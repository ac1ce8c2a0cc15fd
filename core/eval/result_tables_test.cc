#include "core/eval/result_tables.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

using ::testing::HasSubstr;
using testing::TempDir;
using testing::WriteTextFile;

constexpr char kGazeTruthHeader[] =
    "timestamp_ns,event,gaze_x_px,gaze_y_px,eye_x_m,eye_y_m,eye_z_m,point_x_m,point_y_m,"
    "point_z_m,face_id,roi_id\n";

std::string ErrorOf(const absl::Status& status) { return std::string(status.message()); }

TEST(GazeTruthCsvTest, ReadsHitsAndMisses) {
  TempDir dir;
  WriteTextFile(dir / "gaze_truth.csv", std::string(kGazeTruthHeader) +
                                            "100,fixation,10.5,20,0,1,2,3,4,5,7,2\n"
                                            "133,blink,11,21,0,1,2,,,,-1,-1\n");
  const std::vector<GazeTruthSample> samples = ReadGazeTruthCsv(dir / "gaze_truth.csv").value();
  ASSERT_EQ(samples.size(), 2u);
  EXPECT_EQ(samples[0].event, GazeEventType::kFixation);
  EXPECT_EQ(*samples[0].p_hit_world, Eigen::Vector3d(3, 4, 5));
  EXPECT_EQ(samples[0].p_eye_world, Eigen::Vector3d(0, 1, 2));
  EXPECT_EQ(samples[0].roi_id, 2);
  EXPECT_FALSE(samples[1].p_hit_world.has_value());
  EXPECT_EQ(samples[1].event, GazeEventType::kBlink);
}

TEST(GazeTruthCsvTest, BadEventNamesLine) {
  TempDir dir;
  WriteTextFile(dir / "gaze_truth.csv",
                std::string(kGazeTruthHeader) + "100,fixation,1,2,0,1,2,,,,-1,-1\n100,nap,1,2,0,1,2,,,,-1,-1\n");
  EXPECT_THAT(ErrorOf(ReadGazeTruthCsv(dir / "gaze_truth.csv").status()),
              HasSubstr("gaze_truth.csv:3: column 'event': 'nap' is not one of fixation"));
  WriteTextFile(dir / "empty.csv", "");
  EXPECT_THAT(ErrorOf(ReadGazeTruthCsv(dir / "empty.csv").status()), HasSubstr("empty.csv: empty"));
}

TEST(GazeHitsCsvTest, WriteReadRoundTripsExactly) {
  TempDir dir;
  const std::vector<GazeHit> hits = {{5, Eigen::Vector3d(0.1, 1.0 / 3.0, -2e-9), 12, 3},
                                     {6, std::nullopt, -1, -1}};
  ASSERT_TRUE(WriteGazeHitsCsv(hits, dir / "gaze_hits.csv").ok());
  const std::vector<GazeHit> read = ReadGazeHitsCsv(dir / "gaze_hits.csv").value();
  ASSERT_EQ(read.size(), 2u);
  EXPECT_EQ(*read[0].p_hit_world, *hits[0].p_hit_world);
  EXPECT_EQ(read[0].face_id, 12);
  EXPECT_FALSE(read[1].p_hit_world.has_value());
}

// map-gaze writes more columns than a3d-eval reads, in its own order: found by name.
TEST(GazeHitsCsvTest, ExtraColumnsInAnyOrderAreIgnored) {
  TempDir dir;
  WriteTextFile(dir / "gaze_hits.csv",
                "timestamp_ns,status,gaze_x_px,gaze_y_px,point_x_m,point_y_m,point_z_m,face_id,roi_id,distance_m,"
                "origin_x_m,origin_y_m,origin_z_m,direction_x,direction_y,direction_z\n"
                "5,hit,10,20,1,2,3,7,-1,1.5,0,0,0,0,0,1\n"
                "6,invalid_sample,,,,,,-1,-1,,,,,,,\n");
  const std::vector<GazeHit> read = ReadGazeHitsCsv(dir / "gaze_hits.csv").value();
  ASSERT_EQ(read.size(), 2u);
  EXPECT_EQ(*read[0].p_hit_world, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(read[0].face_id, 7);
  EXPECT_FALSE(read[1].p_hit_world.has_value());
}

TEST(FixationsCsvTest, ReadsTimesAndChecksTheirOrder) {
  TempDir dir;
  const std::vector<FixationInterval> written = {{100, 400}, {500, 500}};
  ASSERT_TRUE(WriteFixationsCsv(written, dir / "fixations.csv").ok());
  const std::vector<FixationInterval> read = ReadFixationsCsv(dir / "fixations.csv").value();
  ASSERT_EQ(read.size(), 2u);
  EXPECT_EQ(read[0].start_ns, 100);
  EXPECT_EQ(read[1].end_ns, 500);
  WriteTextFile(dir / "backwards.csv", "start_ns,end_ns\n100,50\n");
  EXPECT_THAT(ErrorOf(ReadFixationsCsv(dir / "backwards.csv").status()),
              HasSubstr("backwards.csv:2: column 'end_ns': 50 is before start_ns 100"));
  WriteTextFile(dir / "unordered.csv", "start_ns,end_ns\n100,150\n50,60\n");
  EXPECT_THAT(ErrorOf(ReadFixationsCsv(dir / "unordered.csv").status()), HasSubstr("unordered.csv:3: column 'start_ns'"));
  WriteTextFile(dir / "no_end.csv", "start_ns,duration_ms\n100,5\n");
  EXPECT_THAT(ErrorOf(ReadFixationsCsv(dir / "no_end.csv").status()), HasSubstr("missing column 'end_ns'"));
}

TEST(PolygonPxTest, ParsesPairsOfAtLeastThreeVertices) {
  EXPECT_EQ(ParsePolygonPx("1 2  3 4 5 6.5")->size(), 3u);
  EXPECT_FALSE(ParsePolygonPx("1 2 3 4").has_value());
  EXPECT_FALSE(ParsePolygonPx("1 2 3 4 5 6 7").has_value());
  EXPECT_FALSE(ParsePolygonPx("1 2 3 4 5 x").has_value());
  EXPECT_FALSE(ParsePolygonPx("1 2 3 4 5 nan").has_value());
}

TEST(FaceRoiCsvTest, ChecksFaceRange) {
  TempDir dir;
  WriteTextFile(dir / "auto.csv", "face_id,roi_id\n0,1\n-2,1\n");
  EXPECT_THAT(ErrorOf(ReadFaceRoiCsv(dir / "auto.csv").status()),
              HasSubstr("auto.csv:3: column 'face_id': -2 is not a face of the mesh"));
  WriteTextFile(dir / "auto.csv", "face_id,roi_id\n0,1\n4,x\n");
  EXPECT_THAT(ErrorOf(ReadFaceRoiCsv(dir / "auto.csv", 10).status()),
              HasSubstr("auto.csv:3: column 'roi_id': 'x' is not an integer"));
}

TEST(RoisJsonTest, ReadsAndNamesTheBadEntry) {
  TempDir dir;
  WriteTextFile(dir / "rois.json", R"({"rois": [
  {"id": 1, "name": "Milk", "product": "Milk", "corners_world": [[0,0,0],[1,0,0],[1,1,0],[0,1,0]]},
  {"id": "two", "name": "Tea"}
]})");
  EXPECT_THAT(ErrorOf(ReadRoisJson(dir / "rois.json").status()),
              HasSubstr("rois.json:3: 'rois[1].id': expected an integer, found string \"two\""));
  WriteTextFile(dir / "rois.json", R"({"rois": [{"id": 4, "corners_world": [[0,0,0]]}]})");
  EXPECT_THAT(ErrorOf(ReadRoisJson(dir / "rois.json").status()), HasSubstr("'rois[0].corners_world'"));
  WriteTextFile(dir / "rois.json", R"({"rois": [{"id": 4, "name": "A"}, {"id": 5}]})");
  const std::vector<RoiDefinition> rois = ReadRoisJson(dir / "rois.json").value();
  ASSERT_EQ(rois.size(), 2u);
  EXPECT_EQ(rois[1].id, 5);
  EXPECT_EQ(rois[0].name, "A");
}

}  // namespace
}  // namespace a3d

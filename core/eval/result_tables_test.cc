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

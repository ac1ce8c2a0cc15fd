// The ROI file formats as the server reads and writes them (roi_files.h).
#include "server/service/roi_files.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace a3d::server {
namespace {

using ::testing::HasSubstr;

TEST(RoiFilesTest, DefinitionsRoundTripInTheDocumentedFormat) {
  auto rois = ParseRoiDefinitionsJson(
      R"({"rois": [{"id": 4, "name": "b", "extra": 1, "parts": [{"part": 1, "image": "b1.png"}, {"part": 0, "image": "img/b0.jpg"}]},
                   {"id": 2, "name": "a", "parts": [{"part": 0, "image": "a.png"}]}]})",
      "defs.json");
  ASSERT_TRUE(rois.ok()) << rois.status();
  ASSERT_EQ(rois->size(), 2u);
  EXPECT_EQ((*rois)[0].parts(1).image(), "img/b0.jpg");
  const std::string written = RoiDefinitionsJson(*rois);
  EXPECT_LT(written.find("\"id\": 2"), written.find("\"id\": 4")) << written;
  EXPECT_LT(written.find("img/b0.jpg"), written.find("b1.png")) << "parts by number: " << written;
  EXPECT_EQ(written.find("extra"), std::string::npos);
  auto again = ParseRoiDefinitionsJson(written, "written");
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(RoiDefinitionsJson(*again), written);
}

TEST(RoiFilesTest, ModelRoisJsonIsCheckedAndOneRoiCanBeRemoved) {
  const std::string text = R"({"rois": [{"id": 1, "name": "a", "faces": 2, "area_m2": 0.5, "centroid_m": [0, 1, 2]},
                                        {"id": 3, "name": "b", "faces": 1, "area_m2": 0.1, "centroid_m": [1, 1, 1]}],
                               "mesh": "kept"})";
  auto rois = ParseModelRoisJson(text, "rois.json");
  ASSERT_TRUE(rois.ok()) << rois.status();
  EXPECT_EQ((*rois)[1].faces(), 1);
  auto removed = RemoveRoiFromModelRoisJson(text, 1);
  ASSERT_TRUE(removed.ok()) << removed.status();
  auto left = ParseModelRoisJson(*removed, "left");
  ASSERT_TRUE(left.ok()) << left.status();
  ASSERT_EQ(left->size(), 1u);
  EXPECT_EQ((*left)[0].id().value(), 3);
  EXPECT_THAT(*removed, HasSubstr("\"mesh\": \"kept\""));
  EXPECT_THAT(std::string(ParseModelRoisJson(R"({"rois": [{"id": 1, "faces": 2, "area_m2": 1, "centroid_m": [0, 1]}]})", "r.json")
                              .status().message()),
              HasSubstr("r.json: ROI 1: 'centroid_m' must be [x, y, z]"));
  EXPECT_THAT(std::string(ParseModelRoisJson(R"({"rois": [{"id": 1, "area_m2": 1, "centroid_m": [0, 1, 2]}]})", "r.json")
                              .status().message()),
              HasSubstr("r.json: ROI 1: 'faces' is missing"));
}

TEST(RoiFilesTest, RoiFacesCountPerRoiAndRemoval) {
  auto faces = ParseRoiFacesCsv("face_id,roi_id\n5,2\n6,2\n9,1\n", "roi_faces.csv");
  ASSERT_TRUE(faces.ok()) << faces.status();
  EXPECT_EQ(faces->at(2), 2);
  EXPECT_EQ(faces->at(1), 1);
  auto removed = RemoveRoiFromRoiFacesCsv("face_id,roi_id\n5,2\n6,2\n9,1\n", 2);
  ASSERT_TRUE(removed.ok()) << removed.status();
  EXPECT_EQ(*removed, "face_id,roi_id\n9,1\n");
  EXPECT_THAT(std::string(ParseRoiFacesCsv("face_id,roi_id\n5,0\n", "roi_faces.csv").status().message()),
              HasSubstr("roi_faces.csv:2: roi_id 0 is not positive"));
}

}  // namespace
}  // namespace a3d::server

// Stage study-saliency on hand-made per-recording maps: the values of the recordings that have
// one are added per vertex, folders without one are reported as skipped, and bad tables or a
// study without any map are refused by name.
#include "workers/study_saliency_stage.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/mesh/ply_io.h"
#include "core/util/file_io.h"
#include "tests/support/test_support.h"
#include "workers/gaze_tables.h"

namespace a3d::workers {
namespace {

using ::testing::HasSubstr;

// A square of two triangles: four vertices.
TriangleMesh Square() {
  TriangleMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  mesh.faces = {{0, 1, 2}, {0, 2, 3}};
  return mesh;
}

class StudySaliencyTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(WritePly(Square(), dir_ / "mesh.ply").ok());
    std::filesystem::create_directories(dir_ / "gaze" / "P01");
    std::filesystem::create_directories(dir_ / "gaze" / "P02");
    std::filesystem::create_directories(dir_ / "gaze" / "P03");  // map-gaze did not run here
    ASSERT_TRUE(WriteSaliencyValues({0.5, 0, 0, 2}, dir_ / "gaze" / "P01" / "saliency_values.csv").ok());
    ASSERT_TRUE(WriteSaliencyValues({0.25, 1, 0, 0}, dir_ / "gaze" / "P02" / "saliency_values.csv").ok());
    std::filesystem::create_directories(dir_ / "out");
  }
  StageContext Context(const std::filesystem::path& input) {
    return StageContext{input, dir_ / "out", {{"mesh", (dir_ / "mesh.ply").string()}}, "study", {}, {}};
  }
  testing::TempDir dir_;
};

TEST_F(StudySaliencyTest, AddsTheRecordingsMapsPerVertex) {
  const absl::StatusOr<StageResult> result = RunStudySaliency(Context(dir_ / "gaze"));
  ASSERT_TRUE(result.ok()) << result.status();
  const absl::StatusOr<std::vector<double>> sum = ReadSaliencyValues(dir_ / "out" / "saliency_values.csv", 4);
  ASSERT_TRUE(sum.ok()) << sum.status();
  EXPECT_THAT(*sum, ::testing::ElementsAre(0.75, 1, 0, 2));
  EXPECT_EQ(result->summary["recordings"].size(), 2u);
  EXPECT_EQ(result->summary["skipped_folders"], nlohmann::json::array({"P03"}));
  EXPECT_EQ(result->summary["saliency_max"], 2.0);
  EXPECT_EQ(result->summary["saliency_vertices"], 3);
  const absl::StatusOr<TriangleMesh> heat_map = ReadPly(dir_ / "out" / "saliency.ply");
  ASSERT_TRUE(heat_map.ok()) << heat_map.status();
  ASSERT_EQ(heat_map->vertex_colors.size(), 4u);
  EXPECT_NE(heat_map->vertex_colors[3], heat_map->vertex_colors[2]);  // the hottest is not the coldest
}

TEST_F(StudySaliencyTest, BadTablesAndAnEmptyStudyAreRefusedByName) {
  ASSERT_TRUE(WriteFileAtomically(dir_ / "gaze" / "P02" / "saliency_values.csv", "vertex,value\n7,1\n").ok());
  const absl::Status out_of_range = RunStudySaliency(Context(dir_ / "gaze")).status();
  EXPECT_EQ(out_of_range.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(out_of_range.message()), HasSubstr("saliency_values.csv:2: vertex 7 is not a vertex of the mesh"));
  ASSERT_TRUE(WriteFileAtomically(dir_ / "gaze" / "P02" / "saliency_values.csv", "vertex,value\n1,abc\n").ok());
  EXPECT_THAT(std::string(RunStudySaliency(Context(dir_ / "gaze")).status().message()),
              HasSubstr(":2: expected 'vertex,value'"));
  const absl::Status empty = RunStudySaliency(Context(dir_ / "gaze" / "P03")).status();
  EXPECT_EQ(empty.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(empty.message()), HasSubstr("run map-gaze"));
  StageContext no_mesh = Context(dir_ / "gaze");
  no_mesh.parameters = nlohmann::json::object();
  EXPECT_THAT(std::string(RunStudySaliency(no_mesh).status().message()), HasSubstr("needs the mesh"));
}

}  // namespace
}  // namespace a3d::workers

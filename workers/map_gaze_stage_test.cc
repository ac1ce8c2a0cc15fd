// Stage map-gaze on a hand-made recording: a pinhole camera standing still 2 m before a wall
// (the left half an ROI), gaze at 100 Hz holding two fixations with a saccade between,
// a blink, samples outside the image, one off the wall's edge and some after the last pose.
// Every sample keeps its row; only the mappable ones get a point; the fixations are found
// where they were held and the saliency peaks at the longer one.

#include "workers/map_gaze_stage.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "absl/strings/str_split.h"
#include "core/capture/recording_io.h"
#include "core/eval/result_tables.h"
#include "core/fusion/free_space.h"
#include "core/fusion/fusion_testing.h"
#include "core/mesh/ply_io.h"
#include "core/scan/tum_format.h"
#include "core/util/file_io.h"
#include "tests/support/test_support.h"

namespace a3d::workers {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

constexpr int64_t kStartNs = 1'000'000'000;
constexpr int64_t kSampleNs = 10'000'000;  // 100 Hz
constexpr double kWallZ = 2.0, kWallHalfWidth = 1.0;
const Camera kCamera = Camera::Pinhole(160, 120, 100, 100, 79.5, 59.5);

// The wall z = 2, x in [-1, 1], y in [-1, 1], as a 21 x 21 vertex grid; faces left of x = 0
// are ROI 1.
TriangleMesh Wall() {
  TriangleMesh mesh;
  constexpr int kN = 21;
  for (int j = 0; j < kN; ++j) {
    for (int i = 0; i < kN; ++i) {
      mesh.vertices.emplace_back(-kWallHalfWidth + 2 * kWallHalfWidth * i / (kN - 1), -1.0 + 2.0 * j / (kN - 1),
                                 kWallZ);
    }
  }
  for (int j = 0; j + 1 < kN; ++j) {
    for (int i = 0; i + 1 < kN; ++i) {
      const int a = j * kN + i;
      for (const Eigen::Vector3i& face :
           {Eigen::Vector3i(a, a + 1, a + kN + 1), Eigen::Vector3i(a, a + kN + 1, a + kN)}) {
        mesh.faces.push_back(face);
        mesh.face_roi.push_back(i < (kN - 1) / 2 ? 1 : -1);
      }
    }
  }
  mesh.vertex_colors.assign(mesh.vertices.size(), Eigen::Matrix<uint8_t, 3, 1>(128, 128, 128));
  return mesh;
}

struct Plan {
  int fixation_b_first = 0;
  int samples = 0;
};

// Samples: 0-39 fixation A at (60, 50) px; 40-42 saccade; 43-102 fixation B at (110, 70);
// 103-107 a blink (invalid); 108-111 outside the image; 112-115 off the wall (x = 5 px);
// 116-139 fixation B again, of which those after 1.3 s have no pose.
Recording MakeRecording(Plan* plan) {
  Recording recording;
  recording.source_format = "test";
  recording.scene_camera = kCamera;
  recording.scene_video.width = kCamera.width;
  recording.scene_video.height = kCamera.height;
  for (int i = 0; i < 14; ++i) recording.scene_video.frame_timestamps_ns.push_back(kStartNs + i * 100'000'000);
  auto add = [&](double x, double y, bool valid) {
    GazeSample sample;
    sample.timestamp_ns = kStartNs + static_cast<int64_t>(recording.gaze.size()) * kSampleNs;
    sample.valid = valid;
    if (valid) sample.gaze_px = {x, y};
    recording.gaze.push_back(sample);
  };
  for (int i = 0; i < 40; ++i) add(60, 50, true);
  for (int i = 1; i <= 3; ++i) add(60 + 12.5 * i, 50 + 5 * i, true);
  plan->fixation_b_first = static_cast<int>(recording.gaze.size());
  for (int i = 0; i < 60; ++i) add(110, 70, true);
  for (int i = 0; i < 5; ++i) add(0, 0, false);
  for (int i = 0; i < 4; ++i) add(-20, 60, true);
  for (int i = 0; i < 4; ++i) add(5, 60, true);
  for (int i = 0; i < 24; ++i) add(110, 70, true);
  plan->samples = static_cast<int>(recording.gaze.size());
  return recording;
}

class MapGazeStageTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(WriteNeutralRecording(MakeRecording(&plan_), dir_ / "recording").ok());
    ASSERT_TRUE(WritePly(Wall(), dir_ / "wall.ply").ok());
    std::vector<TimedPose> still;  // 40 Hz (frames closer than max_pose_gap_ms), ending 1.3 s after the start
    for (int i = 0; i <= 52; ++i) still.push_back({kStartNs + i * 25'000'000, Rigid3d::Identity()});
    ASSERT_TRUE(WriteFileAtomically(dir_ / "trajectory.txt", FormatTumTrajectory(still)).ok());
    fs::create_directories(dir_ / "out");
  }

  StageContext Context(nlohmann::json parameters) {
    return StageContext{dir_ / "recording", dir_ / "out", std::move(parameters), "recording", {}, {}};
  }
  nlohmann::json Inputs() {
    return {{"mesh", (dir_ / "wall.ply").string()}, {"trajectory", (dir_ / "trajectory.txt").string()}};
  }

  // The rows of a CSV file under its header, split into fields.
  std::vector<std::vector<std::string>> Rows(const fs::path& path) {
    std::vector<std::vector<std::string>> rows;
    for (absl::string_view line : absl::StrSplit(testing::ReadTextFile(path), '\n', absl::SkipEmpty())) {
      rows.push_back(absl::StrSplit(line, ','));
    }
    if (!rows.empty()) rows.erase(rows.begin());
    return rows;
  }

  testing::TempDir dir_;
  Plan plan_;
};

TEST_F(MapGazeStageTest, MapsEverySampleKeepsTheUnmappableFindsTheFixationsAndTheSaliencyPeak) {
  const absl::StatusOr<StageResult> result = RunStage("map-gaze", Context(Inputs()));
  ASSERT_TRUE(result.ok()) << result.status();
  const nlohmann::json& report = result->summary;
  EXPECT_EQ(report["samples"], plan_.samples);
  EXPECT_EQ(report["status_counts"]["invalid_sample"], 5);
  EXPECT_EQ(report["status_counts"]["outside_image"], 4);
  EXPECT_EQ(report["status_counts"]["no_surface"], 4);
  EXPECT_GT(report["status_counts"]["no_pose"].get<int>(), 0);
  EXPECT_EQ(report["status_counts"]["hit"].get<int>() + report["status_counts"]["no_pose"].get<int>(),
            plan_.samples - 13);
  EXPECT_EQ(report["fixation_filter"], "ivt");

  // a3d-eval reads the table; every sample has its row, and only hits have a point.
  const absl::StatusOr<std::vector<GazeHit>> hits = ReadGazeHitsCsv(dir_ / "out" / "gaze_hits.csv");
  ASSERT_TRUE(hits.ok()) << hits.status();
  ASSERT_EQ(static_cast<int>(hits->size()), plan_.samples);
  std::vector<std::string> statuses;
  for (const std::vector<std::string>& row : Rows(dir_ / "out" / "gaze_hits.csv")) statuses.push_back(row.at(1));
  ASSERT_EQ(statuses.size(), hits->size());
  for (size_t i = 0; i < hits->size(); ++i) {
    EXPECT_EQ((*hits)[i].p_hit_world.has_value(), statuses[i] == "hit") << i << " " << statuses[i];
    if ((*hits)[i].p_hit_world) {
      EXPECT_NEAR((*hits)[i].p_hit_world->z(), kWallZ, 1e-5);
    }
  }
  EXPECT_EQ(statuses[105], "invalid_sample");
  EXPECT_EQ(statuses[109], "outside_image");
  EXPECT_EQ(statuses[113], "no_surface");
  EXPECT_EQ(statuses.back(), "no_pose");
  // Fixation A lies left of the centre: ROI 1; B right of it: none.
  EXPECT_EQ((*hits)[0].roi_id, 1);
  EXPECT_EQ((*hits)[plan_.fixation_b_first + 5].roi_id, -1);

  const absl::StatusOr<std::vector<FixationInterval>> fixations = ReadFixationsCsv(dir_ / "out" / "fixations.csv");
  ASSERT_TRUE(fixations.ok()) << fixations.status();
  ASSERT_GE(fixations->size(), 2u);
  EXPECT_EQ((*fixations)[0].start_ns, kStartNs);
  EXPECT_NEAR(static_cast<double>((*fixations)[1].start_ns), kStartNs + plan_.fixation_b_first * kSampleNs,
              2 * kSampleNs);
  EXPECT_EQ(report["fixations"].get<size_t>(), fixations->size());
  // Fixation A's point: where its mean ray, through pixel (60, 50), meets the wall 2 m ahead.
  const std::vector<std::vector<std::string>> rows = Rows(dir_ / "out" / "fixations.csv");
  ASSERT_EQ(rows.size(), fixations->size());
  const Eigen::Vector3d a(kWallZ * (60 - 79.5) / 100, kWallZ * (50 - 59.5) / 100, kWallZ);
  EXPECT_LT((Eigen::Vector3d(std::stod(rows[0][4]), std::stod(rows[0][5]), std::stod(rows[0][6])) - a).norm(), 1e-4);
  EXPECT_GE(std::stoi(rows[0][7]), 0);  // a face
  EXPECT_EQ(rows[0][8], "1");           // its ROI
  EXPECT_NEAR(std::stoi(rows[0][3]), 39, 1) << "A's 40 samples less the one whose velocity window reaches the saccade";
  EXPECT_LT(std::stod(rows[0][9]), 0.01) << "a steady fixation has no dispersion";

  // The saliency peaks at fixation B (held longer), at pixel (110, 70).
  const absl::StatusOr<TriangleMesh> heat = ReadPly(dir_ / "out" / "saliency.ply");
  ASSERT_TRUE(heat.ok()) << heat.status();
  EXPECT_EQ(heat->vertex_colors.size(), heat->vertices.size());
  const std::string values = testing::ReadTextFile(dir_ / "out" / "saliency_values.csv");
  ASSERT_THAT(values, ::testing::StartsWith("vertex,value\n"));
  int peak_vertex = -1;
  double peak = 0;
  for (absl::string_view line : absl::StrSplit(values, '\n', absl::SkipEmpty())) {
    const std::vector<std::string> fields = absl::StrSplit(line, ',');
    if (fields[0] == "vertex") continue;
    if (std::stod(fields[1]) > peak) {
      peak = std::stod(fields[1]);
      peak_vertex = std::stoi(fields[0]);
    }
  }
  ASSERT_GE(peak_vertex, 0);
  EXPECT_DOUBLE_EQ(peak, report["saliency_max"].get<double>());
  const Eigen::Vector3f b(kWallZ * (110 - 79.5) / 100, kWallZ * (70 - 59.5) / 100, kWallZ);
  EXPECT_LT((heat->vertices[peak_vertex] - b).norm(), 0.1) << heat->vertices[peak_vertex].transpose();
  EXPECT_EQ(heat->vertex_colors[peak_vertex], (Eigen::Matrix<uint8_t, 3, 1>(255, 0, 0))) << "red at the maximum";
  ASSERT_EQ(result->outputs.size(), 5u);
  EXPECT_EQ(result->outputs[0].first, "gaze_hits");
}

TEST_F(MapGazeStageTest, JobInputsWinOverParametersAndIdtIsChosenByName) {
  StageContext context = Context({{"fixation_filter", "idt"}, {"mesh", "missing.ply"}});
  context.input_files = {{"mesh", dir_ / "wall.ply"}, {"trajectory", dir_ / "trajectory.txt"}};
  const absl::StatusOr<StageResult> result = RunStage("map-gaze", context);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->summary["fixation_filter"], "idt");
  EXPECT_GE(result->summary["fixations"].get<int>(), 2);  // I-DT cuts long fixations at 220 ms
  EXPECT_EQ(result->summary["mesh"]["source"], "job input 'mesh'");
}

TEST_F(MapGazeStageTest, AnEmptyTrajectoryMapsNothingAndSaysWhy) {
  ASSERT_TRUE(WriteFileAtomically(dir_ / "trajectory.txt", FormatTumTrajectory({})).ok());
  const absl::StatusOr<StageResult> result = RunStage("map-gaze", Context(Inputs()));
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->summary["status_counts"]["hit"], 0);
  EXPECT_EQ(result->summary["fixations"], 0);
  EXPECT_THAT(result->summary["warnings"][0].get<std::string>(),
              HasSubstr("did localize-recording localize any frame"));
}

TEST_F(MapGazeStageTest, WithoutMeshOrTrajectoryItSaysWhatToRun) {
  const absl::Status no_mesh = RunStage("map-gaze", Context({{"trajectory", "../trajectory.txt"}})).status();
  EXPECT_EQ(no_mesh.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(no_mesh.message()), HasSubstr("run fuse-mesh first"));
  const absl::Status no_poses = RunStage("map-gaze", Context({{"mesh", "../wall.ply"}})).status();
  EXPECT_THAT(std::string(no_poses.message()), HasSubstr("run localize-recording first"));
  const absl::Status missing =
      RunStage("map-gaze", Context({{"mesh", "../nowhere.ply"}, {"trajectory", "../trajectory.txt"}})).status();
  EXPECT_THAT(std::string(missing.message()), HasSubstr("nowhere.ply"));
  StageContext scan = Context(Inputs());
  scan.subject_kind = "scan";
  EXPECT_THAT(std::string(RunStage("map-gaze", scan).status().message()),
              HasSubstr("works on a recording, not a scan"));
}

// The scan saw a surface 11 cm before the wall (free space carved to 1.85 m) that the mesh
// lacks: every ray reaches the wall through 15 cm of unobserved space, near the wall, so
// each mapped sample becomes "unobserved" with its point at 1.85 m.
TEST_F(MapGazeStageTest, WithTheScansFreeSpaceRaysThroughUnobservedSpaceStopWhereItBegins) {
  fusion::FreeSpaceOptions options;
  options.pixel_stride = 1;
  fusion::FreeSpaceGrid grid(options);
  ASSERT_TRUE(grid.Carve(fusion::testing::RenderPlane(kCamera, Rigid3d::Identity(), Eigen::Vector3d::UnitZ(), 1.89),
                         kCamera, Rigid3d::Identity())
                  .ok());
  ASSERT_TRUE(grid.Write(dir_ / "free_space.bin").ok());
  nlohmann::json parameters = Inputs();
  parameters["free_space"] = (dir_ / "free_space.bin").string();
  const absl::StatusOr<StageResult> result = RunStage("map-gaze", Context(parameters));
  ASSERT_TRUE(result.ok()) << result.status();
  const nlohmann::json& report = result->summary;
  EXPECT_EQ(report["status_counts"]["hit"], 0);
  const int unobserved = report["status_counts"]["unobserved"].get<int>();
  EXPECT_GT(unobserved, 100);
  EXPECT_EQ(report["free_space"]["source"], (dir_ / "free_space.bin").string());
  EXPECT_EQ(report["free_space"]["unobserved_samples"], unobserved);
  EXPECT_DOUBLE_EQ(report["free_space"]["unobserved_share_of_points"].get<double>(), 1.0);
  // All of them, and the grid meets none of the wall: what a free space of another scan would
  // give, and both are said.
  ASSERT_EQ(report["warnings"].size(), 2u) << report["warnings"].dump();
  EXPECT_THAT(report["warnings"][0].get<std::string>(), HasSubstr("100 % of the mapped samples"));
  EXPECT_THAT(report["warnings"][1].get<std::string>(), HasSubstr("the free space barely meets the mesh"));
  // a3d-eval reads their points; they have no face and so no ROI.
  const absl::StatusOr<std::vector<GazeHit>> hits = ReadGazeHitsCsv(dir_ / "out" / "gaze_hits.csv");
  ASSERT_TRUE(hits.ok()) << hits.status();
  int with_point = 0;
  for (const GazeHit& hit : *hits) {
    if (!hit.p_hit_world) continue;
    ++with_point;
    EXPECT_NEAR(hit.p_hit_world->z(), 1.85, 0.025);
    EXPECT_EQ(hit.face_id, -1);
    EXPECT_EQ(hit.roi_id, -1);
  }
  EXPECT_EQ(with_point, unobserved);
  // The fixations' points are checked the same way.
  const std::vector<std::vector<std::string>> fixations = Rows(dir_ / "out" / "fixations.csv");
  ASSERT_FALSE(fixations.empty());
  EXPECT_NEAR(std::stod(fixations[0][6]), 1.85, 0.025);
  EXPECT_EQ(fixations[0][7], "-1");

  // check_unobserved=false takes the mesh's hits as they are.
  parameters["check_unobserved"] = false;
  fs::remove_all(dir_ / "out");
  fs::create_directories(dir_ / "out");
  const absl::StatusOr<StageResult> unchecked = RunStage("map-gaze", Context(parameters));
  ASSERT_TRUE(unchecked.ok()) << unchecked.status();
  EXPECT_EQ(unchecked->summary["status_counts"]["hit"], unobserved);
  EXPECT_TRUE(unchecked->summary["free_space"]["source"].is_null());
  EXPECT_THAT(unchecked->summary["free_space"]["note"].get<std::string>(), HasSubstr("check_unobserved is false"));
  EXPECT_TRUE(unchecked->summary["warnings"].empty());
}

// The scan saw the wall itself (carved to 1.96 m) and from the side, grazing it, so the
// wall's cells are free: the grid belongs to the mesh, every hit stands and nothing is said.
TEST_F(MapGazeStageTest, AFreeSpaceOfTheMeshsOwnScanKeepsTheHitsItSaw) {
  fusion::FreeSpaceOptions options;
  options.pixel_stride = 1;
  fusion::FreeSpaceGrid grid(options);
  ASSERT_TRUE(grid.Carve(fusion::testing::RenderPlane(kCamera, Rigid3d::Identity(), Eigen::Vector3d::UnitZ(), kWallZ),
                         kCamera, Rigid3d::Identity())
                  .ok());
  // From the side, 1 cm behind the wall: rays along it to a plane 1 m beyond its edge.
  const Rigid3d side = fusion::testing::LookAt({-2, 0, kWallZ + 0.01}, {0, 0, kWallZ + 0.01});
  ASSERT_TRUE(grid.Carve(fusion::testing::RenderPlane(kCamera, side, Eigen::Vector3d::UnitX(), 2.0), kCamera, side).ok());
  ASSERT_TRUE(grid.Write(dir_ / "free_space.bin").ok());
  nlohmann::json parameters = Inputs();
  parameters["free_space"] = (dir_ / "free_space.bin").string();
  const absl::StatusOr<StageResult> result = RunStage("map-gaze", Context(parameters));
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->summary["status_counts"]["unobserved"], 0);
  EXPECT_GT(result->summary["status_counts"]["hit"].get<int>(), 100);
  EXPECT_GT(result->summary["free_space"]["mesh_vertices_in_free_cells"].get<double>(), 0.1);
  EXPECT_TRUE(result->summary["warnings"].empty()) << result->summary["warnings"].dump();
}

TEST_F(MapGazeStageTest, AFreeSpaceFileThatIsNotOneIsNamed) {
  testing::WriteTextFile(dir_ / "free_space.bin", "not a grid");
  nlohmann::json parameters = Inputs();
  parameters["free_space"] = (dir_ / "free_space.bin").string();
  const absl::Status status = RunStage("map-gaze", Context(parameters)).status();
  EXPECT_THAT(std::string(status.message()), ::testing::AllOf(HasSubstr("free_space.bin"), HasSubstr("not a free-space grid")));
}

TEST(MapGazeParameters, DefaultsAreTheFiltersOwnAndValuesAreBounded) {
  const absl::StatusOr<MapGazeParameters> defaults = MapGazeParametersFrom(nlohmann::json::object());
  ASSERT_TRUE(defaults.ok()) << defaults.status();
  EXPECT_EQ(defaults->fixation_filter, "ivt");
  EXPECT_DOUBLE_EQ(defaults->ivt.velocity_threshold_deg_s, gaze::IvtOptions().velocity_threshold_deg_s);
  EXPECT_DOUBLE_EQ(defaults->ivt.min_duration_ms, 60);
  EXPECT_DOUBLE_EQ(defaults->idt.max_dispersion_deg, gaze::IdtOptions().max_dispersion_deg);
  EXPECT_DOUBLE_EQ(defaults->saliency.sigma_m, gaze::SaliencyOptions().sigma_m);
  EXPECT_EQ(defaults->mapping.max_pose_gap_ns, gaze::GazeMappingOptions().max_pose_gap_ns);
  const absl::StatusOr<MapGazeParameters> set = MapGazeParametersFrom({{"ivt_velocity_threshold_deg_s", "45"},
                                                                       {"saliency_sigma_m", 0.05},
                                                                       {"ivt_merge_adjacent", false},
                                                                       {"max_pose_gap_ms", 100}});
  ASSERT_TRUE(set.ok()) << set.status();
  EXPECT_DOUBLE_EQ(set->ivt.velocity_threshold_deg_s, 45);
  EXPECT_DOUBLE_EQ(set->saliency.sigma_m, 0.05);
  EXPECT_FALSE(set->ivt.merge_adjacent);
  EXPECT_EQ(set->mapping.max_pose_gap_ns, 100'000'000);
  auto error = [](const nlohmann::json& p) { return std::string(MapGazeParametersFrom(p).status().message()); };
  EXPECT_THAT(error({{"fixation_filter", "ivx"}}), HasSubstr("must be ivt or idt"));
  EXPECT_THAT(error({{"saliency_sigma", 0.1}}), HasSubstr("unknown parameter 'saliency_sigma'"));
  EXPECT_THAT(error({{"saliency_sigma_m", -1}}), HasSubstr("'saliency_sigma_m' must be in [0.001, 10]"));
  EXPECT_THAT(error({{"ivt_min_duration_ms", "long"}}), HasSubstr("'ivt_min_duration_ms' must be a number"));
  EXPECT_THAT(error({{"idt_min_duration_ms", 300}, {"idt_max_duration_ms", 200}}), HasSubstr("at least"));
  EXPECT_THAT(error({{"scan_id", -3}}), HasSubstr("scan_id"));
}

}  // namespace
}  // namespace a3d::workers

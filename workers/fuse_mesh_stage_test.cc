// Stage fuse-mesh on a tiny synthetic scan (workers_testing.h: 80x60 frames of a wall 1 m
// ahead, with the scan's own trajectory).

#include "workers/fuse_mesh_stage.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/mesh/gltf_io.h"
#include "core/mesh/ply_io.h"
#include "core/scan/scan_reader.h"
#include "core/scan/tum_format.h"
#include "core/util/file_io.h"
#include "tests/support/test_support.h"
#include "workers/workers_testing.h"

namespace a3d::workers {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

TEST(FuseMeshStage, ParametersAreCheckedByName) {
  absl::StatusOr<FuseMeshParameters> defaults = FuseMeshParametersFrom(nlohmann::json::object());
  ASSERT_TRUE(defaults.ok()) << defaults.status();
  EXPECT_DOUBLE_EQ(defaults->tsdf.voxel_size_m, 0.01);
  EXPECT_DOUBLE_EQ(defaults->tsdf.truncation_m, 0.04);
  EXPECT_EQ(defaults->tsdf.memory_budget_bytes, 1024LL * 1024 * 1024);
  EXPECT_DOUBLE_EQ(defaults->tsdf.max_depth_m, 4.5);
  EXPECT_TRUE(defaults->tsdf.depth_noise_weighting);
  absl::StatusOr<FuseMeshParameters> set =
      FuseMeshParametersFrom({{"voxel_size_m", "0.02"}, {"memory_budget_mb", 256}, {"frame_stride", "2"},
                              {"depth_noise_weighting", false}});
  ASSERT_TRUE(set.ok()) << set.status();
  EXPECT_FALSE(set->tsdf.depth_noise_weighting);
  EXPECT_DOUBLE_EQ(set->tsdf.truncation_m, 0.08);  // four voxels unless given
  EXPECT_EQ(set->tsdf.memory_budget_bytes, 256LL * 1024 * 1024);
  EXPECT_EQ(set->frame_stride, 2);
  const absl::Status typo = FuseMeshParametersFrom({{"voxel_size", 0.01}}).status();
  EXPECT_THAT(std::string(typo.message()), HasSubstr("voxel_size"));
  EXPECT_THAT(std::string(FuseMeshParametersFrom({{"voxel_size_m", "fine"}}).status().message()),
              HasSubstr("'voxel_size_m' must be a number"));
  EXPECT_THAT(std::string(FuseMeshParametersFrom({{"frame_stride", 0}}).status().message()),
              HasSubstr("'frame_stride' must be in [1, 1000]"));
  EXPECT_THAT(std::string(FuseMeshParametersFrom({{"depth_noise_weighting", "maybe"}}).status().message()),
              HasSubstr("depth_noise_weighting"));
}

StageContext ContextFor(const fs::path& dir, nlohmann::json parameters = nlohmann::json::object()) {
  fs::create_directories(dir / "out");
  return StageContext{dir / "scan", dir / "out", std::move(parameters), "scan", {}, {}};
}

TEST(FuseMeshStage, FusesTheScanWithItsTrajectoryIntoPlyAndGlb) {
  testing::TempDir dir;
  testing::WriteTinyScan(dir.path() / "scan", 4);
  const absl::StatusOr<StageResult> result = RunStage("fuse-mesh", ContextFor(dir.path()));
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->summary["frames_integrated"].get<int>(), 4);
  EXPECT_GT(result->summary["faces"].get<int>(), 0);
  const absl::StatusOr<TriangleMesh> ply = ReadPly(dir.path() / "out" / "mesh.ply");
  ASSERT_TRUE(ply.ok()) << ply.status();
  EXPECT_EQ(static_cast<int>(ply->faces.size()), result->summary["faces"].get<int>());
  EXPECT_EQ(ply->vertex_colors.size(), ply->vertices.size());
  const absl::StatusOr<TriangleMesh> glb = ReadGlb(dir.path() / "out" / "mesh.glb");
  ASSERT_TRUE(glb.ok()) << glb.status();
  EXPECT_EQ(glb->faces.size(), ply->faces.size());
  EXPECT_TRUE(fs::exists(dir.path() / "out" / "report.json"));
  EXPECT_FALSE(fs::exists(dir.path() / "out" / "swap")) << "the swap folder is scratch";
  ASSERT_EQ(result->outputs.size(), 4u);
  EXPECT_EQ(result->outputs[0].first, "mesh");
  // The free space the depth saw through, for map-gaze: every other frame carved.
  EXPECT_EQ(result->outputs[3].first, "free_space");
  const absl::StatusOr<fusion::FreeSpaceGrid> free_space = fusion::FreeSpaceGrid::Read(dir.path() / "out" / "free_space.bin");
  ASSERT_TRUE(free_space.ok()) << free_space.status();
  EXPECT_GT(free_space->free_cells(), 0);
  EXPECT_EQ(result->summary["free_space"]["free_cells"].get<int64_t>(), free_space->free_cells());
  EXPECT_EQ(result->summary["free_space"]["frame_stride"], 2);
}

TEST(FuseMeshStage, FreeSpaceCanBeLeftOutAndItsParametersAreBounded) {
  testing::TempDir dir;
  testing::WriteTinyScan(dir.path() / "scan", 2);
  const absl::StatusOr<StageResult> result = RunStage("fuse-mesh", ContextFor(dir.path(), {{"free_space", false}}));
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->outputs.size(), 3u);
  EXPECT_FALSE(fs::exists(dir.path() / "out" / "free_space.bin"));
  EXPECT_EQ(result->summary["free_space"]["written"], false);
  EXPECT_THAT(std::string(FuseMeshParametersFrom({{"free_space_cell_m", 1.0}}).status().message()),
              HasSubstr("'free_space_cell_m' must be in [0.005, 0.5]"));
  EXPECT_THAT(std::string(FuseMeshParametersFrom({{"free_space_pixel_stride", 0}}).status().message()),
              HasSubstr("'free_space_pixel_stride' must be in [1, 64]"));
  EXPECT_THAT(std::string(FuseMeshParametersFrom({{"free_space_frame_stride", 0}}).status().message()),
              HasSubstr("'free_space_frame_stride' must be in [1, 1000]"));
}

TEST(FuseMeshStage, TrajectoryParameterChoosesTheFrames) {
  testing::TempDir dir;
  testing::WriteTinyScan(dir.path() / "scan", 4);
  absl::StatusOr<RgbdScan> scan = ReadScan(dir.path() / "scan");
  ASSERT_TRUE(scan.ok()) << scan.status();
  // Poses for two of the four frames only (a model that lost the others).
  std::vector<TimedPose> two;
  for (int i : {0, 2}) two.push_back({scan->frames[i].timestamp_ns, Rigid3d()});
  ASSERT_TRUE(WriteFileAtomically(dir.path() / "model_trajectory.txt", FormatTumTrajectory(two)).ok());
  const absl::StatusOr<StageResult> result = RunStage(
      "fuse-mesh", ContextFor(dir.path(), {{"trajectory", (dir.path() / "model_trajectory.txt").string()}}));
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->summary["frames_integrated"].get<int>(), 2);
  EXPECT_THAT(result->summary["poses"].get<std::string>(), HasSubstr("model_trajectory.txt"));
}

TEST(FuseMeshStage, WithoutPosesSaysWhereToGetThem) {
  testing::TempDir dir;
  testing::WriteTinyScan(dir.path() / "scan", 3);
  for (const auto& entry : fs::directory_iterator(dir.path() / "scan")) {
    if (entry.path().filename() == "groundtruth.txt") fs::remove(entry.path());
  }
  const absl::Status status = RunStage("fuse-mesh", ContextFor(dir.path())).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(status.message()), HasSubstr("run build-model first"));
}

TEST(FuseMeshStage, RefusesARecording) {
  testing::TempDir dir;
  fs::create_directories(dir.path() / "scan");
  StageContext context = ContextFor(dir.path());
  context.subject_kind = "recording";
  const absl::Status status = RunStage("fuse-mesh", context).status();
  EXPECT_THAT(std::string(status.message()), HasSubstr("fuse-mesh works on a scan, not a recording"));
}

}  // namespace
}  // namespace a3d::workers

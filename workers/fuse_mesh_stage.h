#pragma once
// Stage "fuse-mesh": the dense textured surface of a scan (core/fusion/tsdf_volume.h).
// Depth and colour of every scan frame with a pose are integrated into a block TSDF volume
// (with a memory budget: blocks swap to a folder under the output while the scan fuses),
// then marching cubes gives the mesh. Writes
//   mesh.ply     binary PLY with vertex colours (what a3d-eval scores as mesh/mesh.ply)
//   mesh.glb     the same mesh as glTF binary, for the server and web viewers
//   report.json  frames integrated, blocks, swap traffic, peak block memory, mesh size,
//                seconds per phase
// and returns them as outputs "mesh", "mesh_glb" and "summary".
//
// Poses, in this order: the job's input file "trajectory" (the server passes the newest
// model's trajectory of the scan), parameter `trajectory` (a TUM file; relative paths are
// relative to the scan folder), the scan's own trajectory (a3d-sim's, Open3D's
// trajectory.log, ICL's pose.txt). A frame is integrated when a pose lies within 10 ms of it.
//
// Parameters (all optional): voxel_size_m (0.01), truncation_m (4 voxels), max_depth_m
// (4.0), memory_budget_mb (1024; 0: unlimited), min_component_faces (50), frame_stride
// (1: every frame), threads (2), trajectory (see above).

#include "absl/status/statusor.h"
#include "core/fusion/free_space.h"
#include "core/fusion/tsdf_volume.h"
#include "workers/stage.h"

namespace a3d::workers {

struct FuseMeshParameters {
  fusion::TsdfOptions tsdf;
  fusion::MeshExtractionOptions extraction;
  int frame_stride = 1;
  std::string trajectory;  // parameter `trajectory`, empty when not given
  // The space the depth saw through (core/fusion/free_space.h), for map-gaze's check of rays
  // through the mesh's holes: parameter `free_space` (default true) writes free_space.bin.
  bool free_space = true;
  fusion::FreeSpaceOptions free_space_options;
  int free_space_frame_stride = 2;  // of the fused frames: the camera moves little in between
};

absl::StatusOr<FuseMeshParameters> FuseMeshParametersFrom(const nlohmann::json& parameters);

absl::StatusOr<StageResult> RunFuseMesh(const StageContext& context);

}  // namespace a3d::workers

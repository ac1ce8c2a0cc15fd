#pragma once
// Dense surface fusion (paper section 3, "Densely Textured Surface Generation"): depth images
// integrated into a truncated signed distance volume (Curless & Levoy 1996) stored sparsely
// in blocks of voxels allocated where surface is (voxel hashing, Niessner et al. 2013), with
// a memory budget: blocks not touched recently are written to a swap folder and read back
// when an integration or the mesh extraction needs them, so a scan larger than memory still
// fuses. Colour is a weighted running average per voxel.
//
// Frames: the volume is in the world frame of the poses (world_from_camera, metres). Voxel
// (i, j, k) of the global grid has its centre at ((i, j, k) + 0.5) * voxel_size_m. Block
// (bx, by, bz) holds the voxels [b * block_voxels, (b + 1) * block_voxels) on each axis.

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/camera/camera.h"
#include "core/features/features.h"
#include "core/geometry/rigid3.h"
#include "core/mesh/triangle_mesh.h"

namespace a3d::fusion {

// Colour images registered with the depth image (same size); read with ReadRgbImage.
using features::ReadRgbImage;
using features::RgbImage;

struct TsdfOptions {
  double voxel_size_m = 0.01;
  double truncation_m = 0.04;  // signed distance band, each side of the surface
  int block_voxels = 8;        // voxels per block edge (8^3 = 512 voxels per block)
  double min_depth_m = 0.2;    // depth outside [min, max] is ignored
  double max_depth_m = 4.5;   // a Kinect v1 style sensor's working range (depth noise weighted)
  float max_weight = 64;       // running averages cap their weight (lets the map adapt)
  // Each observation weighs (sigma(0.4 m) / sigma(d))^2 for the axial noise of a Kinect v1
  // style sensor, sigma(d) = noise_a_m + noise_b_m (d - 0.4 m)^2 (Nguyen, Izadi, Lovell
  // 2012): far, noisy depth then barely moves a surface also seen from near, and still
  // builds surfaces seen only from far. False: weight 1 each (Open3D, KinectFusion).
  bool depth_noise_weighting = true;
  double noise_a_m = 0.0012;
  double noise_b_m = 0.0019;
  // Resident block memory the volume may use; 0: unlimited. Above it the least recently
  // touched blocks are written to `swap_dir` (required then; created) and dropped.
  int64_t memory_budget_bytes = 0;
  std::filesystem::path swap_dir;
  int threads = 2;
  absl::Status Validate() const;
};

struct TsdfVoxel {
  float tsdf = 1.0f;    // signed distance / truncation, in [-1, 1]; 1 = unobserved/free
  float weight = 0.0f;  // 0 = never observed
  std::array<uint8_t, 3> rgb{};
};

using BlockIndex = Eigen::Vector3i;

struct TsdfStats {
  int64_t integrated_frames = 0;
  int64_t blocks = 0;           // allocated (resident + swapped out)
  int64_t resident_blocks = 0;
  int64_t swapped_out_blocks = 0;
  int64_t blocks_written = 0;   // swap files written so far (an unchanged block read back is dropped without one)
  int64_t blocks_read = 0;      // reloads so far
  int64_t resident_bytes = 0;   // voxel memory of the resident blocks
  int64_t peak_resident_bytes = 0;
  // Most blocks one Integrate needed resident at once (band + visible blocks of the frame):
  // the budget cannot hold resident bytes below this, so peak_resident_bytes <=
  // max(memory_budget_bytes, peak_frame_blocks * block bytes).
  int64_t peak_frame_blocks = 0;
};

struct MeshExtractionOptions {
  // Faces of connected components with fewer faces than this are dropped (0: keep all).
  int min_component_faces = 0;
  // A voxel takes part in a cube only with at least this weight (filters single glimpses).
  float min_weight = 0.0f;
};

class TsdfVolume {
 public:
  // InvalidArgument naming the bad option.
  static absl::StatusOr<std::unique_ptr<TsdfVolume>> Create(const TsdfOptions& options);
  ~TsdfVolume();

  // Integrates one registered RGB-D frame: blocks within the truncation band of the depth
  // points are allocated, and every voxel of the blocks in view is updated with the
  // projective signed distance and colour. `rgb` may be null (no colour). InvalidArgument for
  // sizes that do not match the camera; an error from the swap folder is returned as is.
  absl::Status Integrate(const features::DepthImage& depth, const RgbImage* rgb, const Camera& camera,
                         const Rigid3d& world_from_camera);

  // Marching cubes over all blocks (swapped-out blocks are read back into a cache that holds
  // about one slab of blocks of the (z, y, x) walk, without becoming resident): one
  // vertex per zero crossing of a voxel edge, shared by every cube around the edge, also
  // across block seams, so the surface has no cracks and no duplicated vertices. Vertex
  // colours are interpolated along the edge. Faces point out of the surface (towards the
  // camera side, positive TSDF).
  absl::StatusOr<TriangleMesh> ExtractMesh(const MeshExtractionOptions& options = {});

  // The voxel of the global grid, or nullopt when its block was never allocated. Loads a
  // swapped-out block (for tests and tools; not fast).
  absl::StatusOr<std::optional<TsdfVoxel>> VoxelAt(const Eigen::Vector3i& voxel_index);

  // Writes every resident block to the swap folder and drops it (tests of the round trip;
  // FailedPrecondition without a swap folder).
  absl::Status SwapOutAll();

  TsdfStats stats() const;
  const TsdfOptions& options() const;

 private:
  struct Impl;
  explicit TsdfVolume(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Keeps the faces of the connected components (faces sharing a vertex) with at least
// `min_faces` faces, and drops the vertices no face uses (attributes follow).
TriangleMesh RemoveSmallComponents(const TriangleMesh& mesh, int min_faces);

}  // namespace a3d::fusion

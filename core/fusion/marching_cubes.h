#pragma once
// Marching cubes over the blocks of a TsdfVolume (internal to core/fusion). Cubes are formed
// by voxel centres of the global grid, so the cubes of block B reach into its +x, +y, +z
// neighbours. A vertex is made once per zero crossing of a voxel edge and kept in the edge's
// owner block (the block of its lower voxel), so cubes of different blocks share it.
//
// Blocks are walked in (z, y, x) order. Every cube that uses an edge owned by block C has
// its base voxel in C or in a block before C, so C's vertex table can be dropped once C is
// done, and the same holds for voxels a source reads back from swap: only about one slab of
// blocks is held at a time.

#include <vector>

#include "absl/status/statusor.h"
#include "core/fusion/tsdf_volume.h"
#include "core/mesh/triangle_mesh.h"

namespace a3d::fusion::internal {

class BlockSource {
 public:
  virtual ~BlockSource() = default;
  // The voxels of a block (block_voxels^3, x fastest), or nullptr when it is not allocated.
  // The pointer stays valid until ReleaseUpTo passes the block.
  virtual absl::StatusOr<const TsdfVoxel*> Get(const BlockIndex& index) = 0;
  // Blocks up to `index` in (z, y, x) order are not needed any more.
  virtual void ReleaseUpTo(const BlockIndex& index) = 0;
};

struct MarchingCubesParams {
  int block_voxels = 8;
  double voxel_size_m = 0.01;
  float min_weight = 0.0f;  // voxels with weight <= this do not take part
  bool colors = true;       // interpolate vertex colours
};

// `blocks`: every allocated block, sorted by BlockIndexZyxLess.
absl::StatusOr<TriangleMesh> MarchBlocks(const std::vector<BlockIndex>& blocks,
                                         BlockSource& source, const MarchingCubesParams& params);

}  // namespace a3d::fusion::internal

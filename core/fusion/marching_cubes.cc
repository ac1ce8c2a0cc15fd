#include "core/fusion/marching_cubes.h"

#include <array>
#include <cmath>
#include <unordered_map>

#include "core/fusion/block_store.h"
#include "core/fusion/marching_cubes_tables.h"
#include "core/util/status.h"

namespace a3d::fusion::internal {
namespace {

// One block's cubes need the voxels [0, n] on each axis: a copy of the block and the first
// layers of its +x/+y/+z neighbours, gathered into an (n + 1)^3 grid.
struct GatheredGrid {
  int size = 0;  // n + 1
  std::vector<float> tsdf;
  std::vector<uint8_t> valid;  // weight > min_weight
  std::vector<std::array<uint8_t, 3>> rgb;
  int Index(int x, int y, int z) const { return (z * size + y) * size + x; }
};

class BlockMarcher {
 public:
  BlockMarcher(BlockSource& source, const MarchingCubesParams& params)
      : source_(source), params_(params), n_(params.block_voxels) {
    const int m = n_ + 1;
    grid_.size = m;
    grid_.tsdf.resize(m * m * m);
    grid_.valid.resize(m * m * m);
    grid_.rgb.resize(m * m * m);
    for (int c = 0; c < 8; ++c) {
      corner_step_[c] = grid_.Index(kCornerOffset[c][0], kCornerOffset[c][1], kCornerOffset[c][2]);
    }
  }

  absl::Status March(const BlockIndex& block) {
    block_ = block;
    bool has_inside = false, has_outside = false;
    A3D_RETURN_IF_ERROR(Gather(&has_inside, &has_outside));
    if (has_inside && has_outside) MarchCubes();
    vertex_tables_.erase(PackBlockKey(block));  // no later block uses its edges
    source_.ReleaseUpTo(block);
    return absl::OkStatus();
  }

  TriangleMesh TakeMesh() { return std::move(mesh_); }

 private:
  absl::Status Gather(bool* has_inside, bool* has_outside);
  void MarchCubes();
  int EdgeVertex(int i, int j, int k, int base, int edge);
  int32_t* VertexTable(int owner);

  BlockSource& source_;
  const MarchingCubesParams params_;
  const int n_;
  GatheredGrid grid_;
  int corner_step_[8];
  BlockIndex block_;
  int32_t* tables_of_block_[8];  // vertex tables of the 8 blocks block_ + {0,1}^3, lazily
  // Per owner block: the vertex of each owned edge (voxel x 3 axes), -1 while none.
  std::unordered_map<uint64_t, std::vector<int32_t>> vertex_tables_;
  TriangleMesh mesh_;
};

absl::Status BlockMarcher::Gather(bool* has_inside, bool* has_outside) {
  const int n = n_;
  for (int offset = 0; offset < 8; ++offset) {
    const int ox = offset & 1, oy = (offset >> 1) & 1, oz = (offset >> 2) & 1;
    const BlockIndex neighbour = block_ + BlockIndex(ox, oy, oz);
    const TsdfVoxel* voxels = nullptr;
    if (BlockIndexInRange(neighbour)) {
      A3D_ASSIGN_OR_RETURN(voxels, source_.Get(neighbour));
    }
    // The block itself fills [0, n); a neighbour only the grid's layer n on its axes.
    const auto range_begin = [&](int o) { return o == 0 ? 0 : n; };
    const auto range_end = [&](int o) { return o == 0 ? n : n + 1; };
    for (int z = range_begin(oz); z < range_end(oz); ++z) {
      for (int y = range_begin(oy); y < range_end(oy); ++y) {
        for (int x = range_begin(ox); x < range_end(ox); ++x) {
          const int g = grid_.Index(x, y, z);
          const TsdfVoxel* voxel =
              voxels ? &voxels[((z - oz * n) * n + (y - oy * n)) * n + (x - ox * n)] : nullptr;
          const bool valid = voxel != nullptr && voxel->weight > params_.min_weight;
          grid_.valid[g] = valid;
          if (!valid) continue;
          grid_.tsdf[g] = voxel->tsdf;
          grid_.rgb[g] = voxel->rgb;
          (voxel->tsdf < 0 ? *has_inside : *has_outside) = true;
        }
      }
    }
  }
  return absl::OkStatus();
}

void BlockMarcher::MarchCubes() {
  std::fill(std::begin(tables_of_block_), std::end(tables_of_block_), nullptr);
  const int n = n_;
  for (int k = 0; k < n; ++k) {
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < n; ++i) {
        const int base = grid_.Index(i, j, k);
        int case_index = 0;
        bool complete = true;
        for (int c = 0; c < 8 && complete; ++c) {
          const int g = base + corner_step_[c];
          complete = grid_.valid[g];
          if (grid_.tsdf[g] < 0) case_index |= 1 << c;
        }
        if (!complete || case_index == 0 || case_index == 255) continue;
        const CubeCase& cube = CubeCaseFor(case_index);
        int vertex_of_edge[12];
        std::fill(std::begin(vertex_of_edge), std::end(vertex_of_edge), -1);
        for (int t = 0; t < cube.num_triangles; ++t) {
          Eigen::Vector3i face;
          for (int corner = 0; corner < 3; ++corner) {
            const int edge = cube.edges[3 * t + corner];
            if (vertex_of_edge[edge] < 0) vertex_of_edge[edge] = EdgeVertex(i, j, k, base, edge);
            face[corner] = vertex_of_edge[edge];
          }
          mesh_.faces.push_back(face);
        }
      }
    }
  }
}

int32_t* BlockMarcher::VertexTable(int owner) {
  if (tables_of_block_[owner] != nullptr) return tables_of_block_[owner];
  const BlockIndex index = block_ + BlockIndex(owner & 1, (owner >> 1) & 1, (owner >> 2) & 1);
  std::vector<int32_t>& table = vertex_tables_[PackBlockKey(index)];
  if (table.empty()) table.assign(static_cast<size_t>(n_) * n_ * n_ * 3, -1);
  tables_of_block_[owner] = table.data();
  return table.data();
}

// The vertex on edge `edge` of the cube with base voxel (i, j, k) of the current block,
// made on first use by linear interpolation of the TSDF between the edge's voxels.
int BlockMarcher::EdgeVertex(int i, int j, int k, int base, int edge) {
  const int low = kEdgeCorners[edge][0], high = kEdgeCorners[edge][1];
  const int axis = kEdgeAxis[edge];
  const Eigen::Vector3i local(i + kCornerOffset[low][0], j + kCornerOffset[low][1], k + kCornerOffset[low][2]);
  const int owner = (local.x() == n_) | ((local.y() == n_) << 1) | ((local.z() == n_) << 2);
  const Eigen::Vector3i in_owner(local.x() % n_, local.y() % n_, local.z() % n_);
  int32_t& vertex = VertexTable(owner)[((in_owner.z() * n_ + in_owner.y()) * n_ + in_owner.x()) * 3 + axis];
  if (vertex >= 0) return vertex;
  const int ga = base + corner_step_[low], gb = base + corner_step_[high];
  const float ta = grid_.tsdf[ga], tb = grid_.tsdf[gb];
  const double t = ta / (static_cast<double>(ta) - tb);  // signs differ: no division by 0
  Eigen::Vector3d p_grid = (block_ * n_ + local).cast<double>().array() + 0.5;
  p_grid[axis] += t;
  vertex = static_cast<int32_t>(mesh_.vertices.size());
  mesh_.vertices.push_back((p_grid * params_.voxel_size_m).cast<float>());
  if (params_.colors) {
    Eigen::Matrix<uint8_t, 3, 1> color;
    for (int c = 0; c < 3; ++c) {
      color[c] = static_cast<uint8_t>(std::lround(grid_.rgb[ga][c] + t * (grid_.rgb[gb][c] - grid_.rgb[ga][c])));
    }
    mesh_.vertex_colors.push_back(color);
  }
  return vertex;
}

}  // namespace

absl::StatusOr<TriangleMesh> MarchBlocks(const std::vector<BlockIndex>& blocks,
                                         BlockSource& source, const MarchingCubesParams& params) {
  BlockMarcher marcher(source, params);
  for (const BlockIndex& block : blocks) A3D_RETURN_IF_ERROR(marcher.March(block));
  return marcher.TakeMesh();
}

}  // namespace a3d::fusion::internal

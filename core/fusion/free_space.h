#pragma once
// The space the scan saw through. A fused mesh has holes where the scan never looked
// (package tops under a shelf board seen only from below the participants' eye height,
// shelf end panels turned away from): a gaze ray that enters such a hole goes on through the
// unobserved inside of the shelf and hits whatever the scan saw beyond it, often metres
// behind the surface the participant looked at. The mesh alone cannot tell that hit from a
// real one; the scan's depth can, because every depth pixel also says the space between the
// camera and the surface is empty.
//
// FreeSpaceGrid keeps that knowledge as one bit per cell of a regular grid (cell edge
// `cell_size_m`, 2 cm by default): a cell is free once some depth ray passed through it, a
// little short of the surface it measured (`surface_margin_m`, so a surface's own cell and
// its noise stay unobserved). Everything else is unobserved: occupied or never seen.
// Stored sparsely in blocks of 16^3 cells, so memory follows the scanned volume (a 20 x 8 m
// shop: 5-8 MB), not its bounding box.
//
// A gaze ray is then checked against it (ThroughUnobserved): after the ray has been in free
// space, a stretch of unobserved cells longer than `min_hole_m` before the mesh hit, which
// begins near the mesh (the caller's test: a hole lies in a surface, while air the scan never
// looked through is farther from everything), means the ray went through a hole. The
// surface the participant looked at can be no nearer than where that stretch begins, so
// that is the estimate. The stretch that ends at the hit itself is the surface's uncarved
// skin and is accepted while its depth, measured along the surface normal, is within
// `skin_m` (a ray grazing a floor travels far through a thin skin). Why by hand: OctoMap
// (Debian's liboctomap-dev) keeps free / occupied / unknown too, as log-odds occupancy in an
// octree with sensor-model updates; this check needs one bit per cell ("some ray passed
// here"), which a voxel walk (Amanatides & Woo) and a hash map of bit blocks give in about
// 60 lines, at 33 ms per frame. OctoMap's speed on these scans was not measured.
//
// Frames: the grid is in the world frame of the poses (metres). Cell (i, j, k) covers
// [i, i + 1) * cell_size_m on x, and so on.

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/camera/camera.h"
#include "core/features/features.h"
#include "core/geometry/rigid3.h"

namespace a3d::fusion {

struct FreeSpaceOptions {
  double cell_size_m = 0.02;
  // Carving stops this far short of the measured surface: the depth's noise (a few mm near,
  // 2-3 cm at 4 m) must not carve the surface itself.
  double surface_margin_m = 0.04;
  int pixel_stride = 4;       // every n-th pixel in x and y is carved (the motion fills the rest)
  double min_depth_m = 0.2;   // depth outside [min, max] carves nothing (as in TsdfOptions)
  double max_depth_m = 4.5;
  absl::Status Validate() const;
};

struct UnobservedCheckOptions {
  // A run of unobserved cells shorter than this, along the ray, is a gap in the scan's
  // coverage of open space, not a hole in a surface.
  double min_hole_m = 0.1;
  // How deep (along the surface normal) the unobserved skin in front of a hit may be:
  // surface_margin_m plus two cells for the grid's quantization.
  double skin_m = 0.08;
  // A hole lies in a surface: the run must begin this near the mesh (the hole's edge), which
  // the caller checks (ThroughUnobserved's `entry_at_a_surface`). Unobserved air, which the
  // scan never looked through, is farther from everything.
  double max_edge_distance_m = 0.2;
};

class FreeSpaceGrid {
 public:
  explicit FreeSpaceGrid(const FreeSpaceOptions& options = {});

  // Marks the cells between the camera centre and each sampled depth pixel's surface point
  // (less the margin) free. Checks that the depth image matches the camera's size.
  absl::Status Carve(const features::DepthImage& depth, const Camera& camera, const Rigid3d& world_from_camera);

  bool IsFree(const Eigen::Vector3i& cell) const;
  bool IsFreeAt(const Eigen::Vector3d& point_world) const;
  Eigen::Vector3i CellOf(const Eigen::Vector3d& point_world) const;
  double cell_size_m() const { return options_.cell_size_m; }
  int64_t free_cells() const;
  size_t blocks() const { return blocks_.size(); }

  // For a ray origin + t * direction (unit direction) that meets the mesh at t = hit_m,
  // with the mesh's normal there (any length, either side): where the surface behind a hole
  // begins, when the ray reached the hit through unobserved space (see the file comment);
  // nullopt when the hit is what the scan saw. A run is a hole only if
  // `entry_at_a_surface(t)` holds where it begins (null: every run may be); the first run
  // that is becomes the answer.
  std::optional<double> ThroughUnobserved(const Eigen::Vector3d& origin_world, const Eigen::Vector3d& direction_world,
                                          double hit_m, const Eigen::Vector3d& hit_normal_world,
                                          const UnobservedCheckOptions& options,
                                          const std::function<bool(double)>& entry_at_a_surface = nullptr) const;

  // A small binary file: a header (magic, version, cell size, margin, block count), then
  // each block's key and bits. Read checks the header and the length.
  absl::Status Write(const std::filesystem::path& path) const;
  static absl::StatusOr<FreeSpaceGrid> Read(const std::filesystem::path& path);

  static constexpr int kBlockCells = 16;  // per edge
  using Block = std::array<uint64_t, kBlockCells * kBlockCells * kBlockCells / 64>;

 private:
  // The block MarkCell wrote last, for one Carve (rays visit long runs of cells of one
  // block). A pointer into the flat map stays valid until the next insertion, which
  // replaces it.
  struct LastBlock {
    uint64_t key = ~uint64_t{0};
    Block* block = nullptr;
  };
  void MarkSegment(const Eigen::Vector3d& from_world, const Eigen::Vector3d& to_world, LastBlock& last);
  void MarkCell(const Eigen::Vector3i& cell, LastBlock& last);

  FreeSpaceOptions options_;
  absl::flat_hash_map<uint64_t, Block> blocks_;
};

}  // namespace a3d::fusion

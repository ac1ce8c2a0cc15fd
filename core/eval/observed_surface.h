#pragma once
// The part of the true surface that the scan's depth sensor measured: the reference for mesh
// completeness (docs/evaluation.md, "Mesh").
//
// Why not a3d-sim's face flag `visible`: it marks a whole face as soon as one pixel of it
// returned depth in one frame, so a wall seen in one corner, or a package side hidden by its
// neighbour but for a sliver, counted entirely, and completeness asked for surface no frame
// ever measured. Here one ray per pixel of every `frame_stride`-th true scan pose is cast into
// the true mesh, and a hit counts when the simulated sensor returns depth for it (z-depth in
// [min_range_m, max_range_m], |cos incidence| >= grazing_cos_min, as in
// core/sim/depth_model.h; its random drop-out at depth edges is not modelled). Each return
// marks the cells of a `cell_size_m` grid that its pixel's footprint covers: a disk in the
// surface's tangent plane of half a pixel diagonal (at that depth, divided by the incidence
// cosine) around the hit. A point is observed when its cell is marked. So the seen surface is tiled without gaps, and
// the reference reaches at most a footprint and a cell beyond what was seen
// (an earlier version marked 1 cm cells and their 26 neighbours, which added 10 % of
// unseen border to `small`'s reference: completeness there read 0.948 instead of 0.982).

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "absl/container/flat_hash_set.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/camera/camera.h"
#include "core/geometry/rigid3.h"
#include "core/raycast/raycast_scene.h"

namespace a3d {

struct ObservedSurfaceOptions {
  // The depth sensor (a3d-sim's D/config.json "depth" section has the values it used).
  double min_range_m = 0.5;
  double max_range_m = 4.5;
  double grazing_cos_min = 0.2;
  // Every n-th scan pose is cast. 1: on `small`, every 2nd frame missed 2 % of the area
  // (glimpses that one frame catches and the next does not).
  int frame_stride = 1;
  double cell_size_m = 0.005;
  int threads = 0;  // 0: one per hardware thread
  absl::Status Validate() const;
};

class ObservedSurface {
 public:
  // Casts the frames of `world_from_camera` (true poses of the depth camera `camera`) into
  // `truth_scene`. Fails for invalid options or camera, and for hits farther than about
  // 10 km from the origin (the cell keys would overflow).
  static absl::StatusOr<ObservedSurface> FromScan(const RaycastScene& truth_scene,
                                                  const Camera& camera,
                                                  const std::vector<Rigid3d>& world_from_camera,
                                                  const ObservedSurfaceOptions& options = {});

  bool Observed(const Eigen::Vector3f& p_world) const;

  int64_t marked_cells() const { return static_cast<int64_t>(cells_.size()); }
  int64_t frames_cast() const { return frames_cast_; }
  int64_t depth_returns() const { return depth_returns_; }
  double cell_size_m() const { return cell_size_m_; }

 private:
  ObservedSurface() = default;
  absl::flat_hash_set<uint64_t> cells_;
  double cell_size_m_ = 0.01;
  int64_t frames_cast_ = 0;
  int64_t depth_returns_ = 0;
};

}  // namespace a3d

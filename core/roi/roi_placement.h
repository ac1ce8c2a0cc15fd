#pragma once
// ROI placements: where the ROIs' reference images lie in the scene, as planar 3D quads,
// from the 2D detections of detect-rois, the scan's camera poses and its mesh; and the
// visible outline of every placement in every frame with a pose (docs/rois.md,
// "Propagation").
//
// SIFT finds a reference only where it is seen large and not too obliquely, so most frames
// that show a package have no detection of it (issue 8's recall). The model knows better:
// once a package has been found in a few frames, its place is known in 3D, and every other
// frame's pose says where it appears and the mesh says what covers it. So
//   1. lifting: each detection's reference is sampled on a grid through its homography; the
//      rays through the samples hit the mesh; a plane is fitted to the hits (RANSAC, then
//      least squares on the inliers) and the rays through the reference's four corners are
//      cut with it: a 3D quad;
//   2. placements: the quads of one ROI part that agree (mean corner distance below
//      merge_fraction of the diagonal) are one placement, with the per-corner median of
//      their corners. A placement needs detections in min_frames frames, so one wrong
//      detection makes none; two placements of different ROIs at one place (look-alikes
//      both accepted somewhere) keep the one with conflict_support_ratio times the frames,
//      or neither when none has, and the losers' detections are named
//      (ContradictedDetections);
//   3. outlines: in each view, a grid of samples on each placement's quad (and the points
//      under the image border's cut) is projected with the camera model; a sample counts
//      when it is in the image and the ray from the camera reaches it unoccluded; the
//      outline is the convex hull of the samples that count (as a3d-sim's truth is the hull
//      of the visible pixels), given at least min_visible_share of them count.
//
// Pixel coordinates are the camera's (core/camera: pixel (c, r) spans c +- 0.5, r +- 0.5),
// the image is [-0.5, width - 0.5] x [-0.5, height - 0.5].
//
// Hand-written: OpenCV and PCL fit planes, neither turns image detections into 3D
// placements or renders their visible outlines against a mesh.

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/camera/camera.h"
#include "core/geometry/rigid3.h"
#include "core/mesh/triangle_mesh.h"

namespace a3d::roi {

struct RoiPlacementOptions {
  // Rays per side of the grid cast through a detection's reference to find its plane.
  int lift_grid = 7;
  // Mesh hits within this distance of the plane are its inliers ...
  double plane_inlier_m = 0.01;
  // ... a detection is lifted only when at least this many rays hit the mesh ...
  int min_plane_hits = 10;
  // ... and at least this share of the hits are inliers (the rest: the shelf behind a
  // package's edge, an occluder).
  double min_plane_inlier_share = 0.6;
  // A corner ray meeting the plane at more than this angle from its normal is not cut.
  double max_corner_angle_deg = 80;
  // Two quads of one ROI part are one placement when their corners lie within this
  // fraction of the placement's diagonal of each other, on average.
  double merge_fraction = 0.25;
  // A placement needs detections in at least this many frames.
  int min_frames = 2;
  // Of two placements of different ROIs at one place, the one with at least this many
  // times the other's frames stays; with neither, both go.
  double conflict_support_ratio = 2.0;
  // Samples per side of the grid on a placement's quad for its outline.
  int outline_grid = 12;
  // A sample is occluded when the ray from the camera hits the mesh more than this much
  // before it.
  double occlusion_tolerance_m = 0.02;
  // Outlines with a smaller area are not reported ...
  double min_outline_area_px = 50;
  // ... nor those of a placement mostly hidden: of its samples in the image, fewer than this
  // share unoccluded. The hull of a few scattered samples is no outline, and the mesh's
  // occluders are least reliable at their edges (on `paper`, 95 % of the outlines below a
  // share of 0.3 were wrong; docs/benchmarks.md).
  double min_visible_share = 0.5;
  // Samples must be at least this far in front of the camera.
  double min_depth_m = 0.05;

  // InvalidArgument naming the option and its bounds.
  absl::Status Validate() const;
};

// One 2D detection to lift: the reference's outer corners in the frame (through the
// detection's homography; they may lie outside the image), in the order top-left,
// top-right, bottom-right, bottom-left of the reference.
struct DetectedQuad {
  int roi_id = 0;
  int part = 0;
  int64_t frame_index = 0;
  double score = 0;
  std::array<Eigen::Vector2d, 4> corners_px;
};

struct RoiPlacement {
  int roi_id = 0;
  int part = 0;
  std::array<Eigen::Vector3d, 4> corners_world;  // the reference's corners, same order
  int frames = 0;                                // distinct frames with an agreeing detection
  std::vector<int64_t> frame_indices;            // those frames, ascending
  int detections = 0;
  double score = 0;  // mean score of those detections
};

// A placement's visible outline in one view.
struct PlacementOutline {
  int placement = 0;  // index into the placements given
  int roi_id = 0;
  int part = 0;
  std::vector<Eigen::Vector2d> polygon_px;  // convex (OpenCV's hull order), pixel coordinates
  double visible_share = 0;                 // of the samples in the image, the unoccluded
};

struct PlacementStats {
  int64_t detections = 0;  // given to AddDetection
  int64_t lifted = 0;
  int64_t too_few_hits = 0;   // fewer than min_plane_hits rays hit the mesh
  int64_t not_planar = 0;     // too few hits on one plane
  int64_t corner_failed = 0;  // a corner ray misses the plane, behind or too oblique
  int64_t clusters = 0;
  int64_t placements = 0;
  int64_t dropped_few_frames = 0;
  int64_t dropped_conflict = 0;  // another ROI's placement at the same place, or a duplicate
  int64_t contradicted_detections = 0;  // ContradictedDetections().size()
};

class RoiPlacementFinder {
 public:
  // Fails for invalid options, an invalid mesh or an Embree error.
  static absl::StatusOr<std::unique_ptr<RoiPlacementFinder>> Create(const TriangleMesh& mesh,
                                                                    const RoiPlacementOptions& options);
  ~RoiPlacementFinder();
  RoiPlacementFinder(const RoiPlacementFinder&) = delete;
  RoiPlacementFinder& operator=(const RoiPlacementFinder&) = delete;

  // Lifts one detection seen by `camera` at `world_from_camera`; false (counted in stats)
  // when it cannot be lifted. InvalidArgument for an invalid camera or a non-finite pose.
  absl::StatusOr<bool> AddDetection(const Camera& camera, const Rigid3d& world_from_camera, const DetectedQuad& detection);

  // The placements of the detections so far, by ROI id, part, then most frames first.
  std::vector<RoiPlacement> Placements();

  // After Placements(): the detections (numbered from 0 in the order AddDetection was
  // called, lifted or not) whose placement lost to, or could not be told from, another
  // ROI's placement at the same place. Each looked right in its frame, but the frames
  // together say otherwise: detect-rois drops them (reason "lookalike_3d").
  const std::vector<int64_t>& ContradictedDetections() const;

  // After Placements(): the clusters with detections in fewer than min_frames frames, by ROI
  // id and part, neither checked against each other nor against the placements. detect-rois
  // confirms some by their appearance in the other frames (placement_appearance.h).
  const std::vector<RoiPlacement>& FewFramePlacements() const;

  // The outlines of `placements` visible in the view (occluded by the mesh, cut by the
  // image border), in the order of `placements`.
  std::vector<PlacementOutline> Outlines(const Camera& camera, const Rigid3d& world_from_camera,
                                         const std::vector<RoiPlacement>& placements) const;

  const PlacementStats& stats() const;

 private:
  struct Impl;
  explicit RoiPlacementFinder(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// True when the two placements are at one place (centres within a share of the smaller
// diagonal, planes nearly parallel): the test Placements() resolves look-alike conflicts by.
bool AtOnePlace(const RoiPlacement& a, const RoiPlacement& b);

// The homography taking the unit square's corners (0,0), (1,0), (1,1), (0,1) to `corners`
// (nullopt when three of them are collinear).
std::optional<Eigen::Matrix3d> SquareToQuad(const std::array<Eigen::Vector2d, 4>& corners);

}  // namespace a3d::roi

#pragma once
// Stage "detect-rois" (issue 8, docs/rois.md): the ROIs' reference images found in a scan's
// HD video (or its colour frames when it has none) by core/roi/roi_detection.h: SIFT, ratio
// test, RANSAC homography, polygon sanity, the look-alike contest and the temporal filter.
// With the mesh and the colour camera's trajectory, the kept detections are lifted onto the
// mesh as placements and carried to every frame with a pose (core/roi/roi_placement.h,
// "propagation"); the package fronts the mesh proposes are matched against the references
// and those that clearly show one become placements too (core/roi/front_proposals.h, "the
// front search"). Writes
//   detections.csv  frame_index,timestamp_ns,roi_id,part,score,inliers,polygon_px,source: the
//                   kept detections (source "detected") and the placements' outlines in the
//                   frames (source "propagated"); a3d-eval's roi2d/detections.csv
//   rejected.csv    the detector's dropped candidates, plus reason (polygon, lookalike, temporal,
//                   weak: fewer than min_inliers inliers, used only to find placements;
//                   lookalike_3d: its placement lost to a look-alike's at the same place)
//   placements.json with propagation: each placement's 3D corners, frames, detections, score
//   fronts.csv      with the front search: every proposed front, its best reference, outcome
//   report.json     frames, seconds, fps, detections, propagation, rejections per ROI and reason
// and returns them as outputs "detections", "rejected", "placements", "fronts" and "summary".
//
// Input folder: the scan. The definitions: the job's input file "definitions" (the server
// passes the study's) or parameter `definitions` (roi_definitions.json, docs/rois.md). The
// mesh and trajectory: job inputs "mesh" and "trajectory" (the server passes them when the
// scan has a model and a mesh) or parameters `mesh` and `trajectory`.
// Parameters (all optional besides the definitions): definitions, frame_stride (1),
// ratio (0.8), min_inliers (12), ransac_threshold_px (5), max_instances_per_reference (6),
// min_area_px (900), lookalike_iou (0.3), temporal_window_s (1.5), temporal_support_window_s
// (0.5), temporal_max_corner_error (0.15), require_temporal_support (true), frame_max_features
// (6000); propagation: mesh, trajectory, propagate (true), max_pose_gap_ms (70),
// min_placement_frames (2), plane_inlier_m (0.01), merge_fraction (0.25),
// conflict_support_ratio (2), occlusion_tolerance_m (0.02), min_outline_area_px (50),
// min_visible_share (0.5), duplicate_iou (0.3), min_inliers_placed (6), contrast_threshold
// (0.03), reference_size_px (480), confirm_by_appearance (true), appearance_min_ncc (0.6),
// appearance_margin (0.1), appearance_min_area_px (800); the front search: search_fronts
// (true), front_views (2), front_min_ncc (0.6), front_margin (0.1), front_top_step_m (0.02),
// front_max_pieces_joined (3), front_max_edge_shift_m (0.02), front_refine_references (3),
// front_lookalike_margin (0.1).

#include "absl/status/statusor.h"
#include "core/roi/roi_detection.h"
#include "core/roi/front_proposals.h"
#include "core/roi/roi_placement.h"
#include "workers/stage.h"

namespace a3d::workers {

struct DetectRoisParameters {
  std::string definitions;  // parameter `definitions`, empty when not given
  int frame_stride = 1;
  roi::RoiDetectorOptions detector;
  // Propagation (docs/rois.md): with a mesh and the scan camera's trajectory.
  std::string mesh;        // parameter `mesh`, empty when not given
  std::string trajectory;  // parameter `trajectory`
  bool propagate = true;
  int64_t max_pose_gap_ns = 70'000'000;
  roi::RoiPlacementOptions placement;
  // A placement's outline is not added to a frame where a detection of its ROI overlaps it
  // by more than this IoU (the detection is kept instead).
  double duplicate_iou = 0.3;
  // With propagation, detections with at least this many inliers (and fewer than
  // detector.min_inliers) are searched for and lifted, but reported only through the
  // placements they help make (rejected.csv reason "weak" for the detection itself).
  int min_inliers_placed = 6;
  // Placements detected in fewer than placement.min_frames frames join the placements when
  // another frame shows them (core/roi/placement_appearance.h): the reference warped there
  // by the placement's quad correlates with the frame over the visible outline (at least
  // appearance_min_area_px) at appearance_min_ncc or more, and by appearance_margin more
  // than every look-alike reference (one of the same size) warped the same way.
  bool confirm_by_appearance = true;
  double appearance_min_ncc = 0.6;
  double appearance_margin = 0.1;
  double appearance_min_area_px = 800;
  // The front search (core/roi/front_proposals.h): the package fronts the mesh proposes,
  // away from every placement, are matched against every reference in their front_views
  // largest views (each at least appearance_min_area_px); a front that shows one reference
  // clearly (front_match) becomes a placement.
  bool search_fronts = true;
  int front_views = 2;
  roi::FrontProposalOptions front_proposals;
  roi::FrontMatchOptions front_match;
};

absl::StatusOr<DetectRoisParameters> DetectRoisParametersFrom(const nlohmann::json& parameters);

absl::StatusOr<StageResult> RunDetectRois(const StageContext& context);

}  // namespace a3d::workers

#pragma once
// Stage "project-rois" (issue 8): the 2D ROI polygons of a scan's frames (detect-rois'
// detections.csv, or manual polygons in the same columns) voted onto the mesh faces
// (core/roi/roi_projection.h: projection, Embree visibility, in/out votes, at least
// min_in_votes views), with manual 3D ROIs (rois3d.json) on top. Writes (docs/rois.md)
//   roi_faces.csv   face_id,roi_id per labelled face (a3d-eval's roi3d/auto.csv)
//   rois.json       per ROI: name, faces, area, centroid and connected components
//   mesh_rois.ply   the mesh with the per-face roi_id property (for map-gaze)
//   report.json     polygons used, frames without a pose, votes, faces per ROI, seconds
// and returns them as outputs "roi_faces", "rois", "mesh_rois" and "summary".
//
// Input folder: the scan (camera.json, and hd_rgb.txt or rgb.txt: the frames `frame_index`
// counts). The mesh: job input file "mesh" or parameter `mesh`; the colour camera's poses
// in the mesh's frame: input "trajectory" or parameter `trajectory` (TUM); the polygons:
// input "polygons" or parameter `polygons`; manual 3D ROIs: input "rois3d" or parameter
// `rois3d`; names: input "definitions" or parameter `definitions` (roi_definitions.json).
// An HD frame's pose is the trajectory interpolated at its time composed with
// camera.json's hd_camera.rgb_from_hd.
//
// Parameters (all optional): mesh, trajectory, polygons, rois3d, definitions, source (auto:
// hd_rgb when the scan has an HD stream, else rgb), max_pose_gap_ms (70), min_in_votes (2),
// vote_threshold (0.5), margin_fraction (0.25), occlusion_tolerance_m (0.02),
// max_view_angle_deg (90 = no limit), max_distance_m (0 = no limit), min_component_faces (0),
// min_component_area_m2 (0), threads (2).

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "core/roi/roi_projection.h"
#include "workers/stage.h"

namespace a3d::workers {

struct ProjectRoisParameters {
  std::string mesh;  // path parameters, empty when not given
  std::string trajectory;
  std::string polygons;
  std::string rois3d;
  std::string definitions;
  std::string source = "auto";  // "auto", "hd_rgb" or "rgb": the frames frame_index counts
  int64_t max_pose_gap_ns = 70'000'000;
  roi::RoiProjectionOptions projection;
};

absl::StatusOr<ProjectRoisParameters> ProjectRoisParametersFrom(const nlohmann::json& parameters);

absl::StatusOr<StageResult> RunProjectRois(const StageContext& context);

}  // namespace a3d::workers

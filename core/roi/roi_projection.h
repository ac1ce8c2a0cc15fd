#pragma once
// 3D ROIs on a mesh from 2D ROI polygons in camera views (issue 8, "project-rois"; the paper
// projects every mesh surface into the keyframes with ROI detections and checks whether it
// falls inside the ROI polygon). Per view, every face centroid is projected through the
// view's camera; the faces near a polygon cast one ray each from the camera centre (Embree,
// 16-ray packets) to see whether they are visible; a visible face inside a polygon of ROI r
// gets an "in" vote for r, one outside every polygon of r but inside r's margin (the
// polygon's bounding box grown by `margin_fraction`) an "out" vote. A face joins r when it
// has at least `min_in_votes` in-votes and in / (in + out) >= `vote_threshold`, so a single
// wrong 2D detection cannot make a 3D ROI on its own. Manual 3D ROIs (face sets, boxes,
// planar polygons with a thickness) override the votes where they reach.
//
// Pixel coordinates are the camera's (core/camera: the centre of pixel (c, r) is (c, r)).
// The polygons of roi2d.csv / detections.csv are drawn on pixel corners in those same
// coordinates (a3d-sim's hull of pixel (c, r) has the corners c +- 0.5, r +- 0.5), so they
// are used as they are, with no half-pixel shift.
//
// Hand-written: no library votes mesh faces against image polygons (Open3D and PCL have the
// projection and the ray casting, not the voting or the labelling).

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/camera/camera.h"
#include "core/geometry/rigid3.h"
#include "core/mesh/triangle_mesh.h"
#include "core/raycast/raycast_scene.h"

namespace a3d::roi {

struct RoiProjectionOptions {
  // A face joins ROI r with at least this many in-votes (views that saw it inside a polygon
  // of r) ...
  int min_in_votes = 2;
  // ... and at least this fraction of in-votes among its in- and out-votes for r.
  double vote_threshold = 0.5;
  // The margin around a polygon where visible faces outside it get an out-vote: its
  // bounding box grown on every side by this fraction of the box's width / height.
  double margin_fraction = 0.25;
  // A face is visible in a view when the ray from the camera centre toward its centroid
  // first hits that face, or hits something at most this much nearer than the centroid.
  double occlusion_tolerance_m = 0.02;
  // Faces seen more obliquely than this (the angle between the face's normal, either side,
  // and the ray from the camera) get no vote: the sides and tops of packages seen edge-on
  // fall inside the front's polygon by a pixel or two (90: no limit). Off by default: on the
  // true (flat-faced) mesh 80 drops 29 % of the wrong faces and no right one, but the faces
  // of a fused mesh tilt too much for a per-face normal (the median ROI overlap falls from
  // 0.85 to 0.76; docs/rois.md).
  double max_view_angle_deg = 90;
  // Faces farther than this from the camera centre get no vote (0: no limit).
  double max_distance_m = 0;
  // Connected components (faces sharing a vertex) of an automatic ROI with fewer faces or
  // less area are dropped (0: keep all).
  int min_component_faces = 0;
  double min_component_area_m2 = 0;
  // Threads projecting faces and casting rays (each a run of blocks of faces); the labels do
  // not depend on it.
  int threads = 1;

  // InvalidArgument naming the option and its bounds.
  absl::Status Validate() const;
};

// One ROI's polygon in a view, in the view camera's pixel coordinates (see above); either
// orientation, simple (not necessarily convex).
struct ViewPolygon {
  int roi_id = 0;                           // > 0
  std::vector<Eigen::Vector2d> polygon_px;  // >= 3 finite vertices
};

struct RoiView {
  std::string name;  // for messages, e.g. "hd_rgb.txt frame 12"
  Camera camera;
  Rigid3d world_from_camera;
  std::vector<ViewPolygon> polygons;
};

// A manually drawn 3D ROI: the faces whose centroid it contains get `roi_id`.
struct ManualRoi3d {
  enum class Kind { kFaces, kBox, kPolygon };
  int roi_id = 0;  // > 0
  Kind kind = Kind::kFaces;
  std::vector<int> faces;                                   // kFaces
  Eigen::Vector3d box_min_world = Eigen::Vector3d::Zero();  // kBox, axis-aligned, inclusive
  Eigen::Vector3d box_max_world = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> polygon_world;  // kPolygon: >= 3 vertices, planar, in order
  double thickness_m = 0.02;                   // kPolygon: the slab is +- thickness_m / 2
  std::string name;                            // for messages, e.g. "rois3d.json roi 2"
};

struct RoiComponent {
  int faces = 0;
  double area_m2 = 0;
  Eigen::Vector3d centroid_world = Eigen::Vector3d::Zero();  // area-weighted face centroids
};

struct Roi3d {
  int roi_id = 0;
  int faces = 0;
  double area_m2 = 0;
  Eigen::Vector3d centroid_world = Eigen::Vector3d::Zero();
  std::vector<RoiComponent> components;  // largest area first
};

// What the votes did for one ROI.
struct RoiVoteStats {
  int views = 0;  // views with a polygon of the ROI
  int polygons = 0;
  int64_t faces_in_voted = 0;   // faces with at least one in-vote
  int64_t faces_out_voted = 0;  // faces with at least one out-vote
  int64_t in_votes = 0;
  int64_t out_votes = 0;
  int64_t faces_accepted = 0;            // passed min_in_votes and vote_threshold
  int64_t faces_lost_to_other_rois = 0;  // accepted, but another ROI had more in-votes
  int64_t faces_in_dropped_components = 0;
  int64_t faces_automatic = 0;  // labelled by the votes (before manual ROIs)
  int64_t faces_manual = 0;     // labelled by manual 3D ROIs
};

struct RoiProjectionStats {
  int views = 0;
  int polygons = 0;
  int64_t faces_in_view = 0;            // summed over views: centroid in front, inside the image
  int64_t faces_too_oblique = 0;        // near a polygon but beyond max_view_angle_deg
  int64_t rays_cast = 0;                // faces near a polygon, summed over views
  int64_t faces_visible = 0;            // of those, not occluded
  int64_t faces_voted = 0;              // distinct faces with any vote
  std::map<int, RoiVoteStats> per_roi;  // by ROI id
};

struct RoiProjectionResult {
  std::vector<int> face_roi;  // one per face of the mesh, -1 none
  std::vector<Roi3d> rois;    // every ROI with at least one face, by id
  RoiProjectionStats stats;
};

// Accumulates the votes of views one at a time (so a caller can report progress and stop
// between views), then labels the faces. The mesh must outlive the projector.
class RoiProjector {
 public:
  // Fails for invalid options, an invalid mesh (ValidateMesh) or an Embree error.
  static absl::StatusOr<std::unique_ptr<RoiProjector>> Create(const TriangleMesh& mesh,
                                                              const RoiProjectionOptions& options);
  ~RoiProjector();
  RoiProjector(const RoiProjector&) = delete;
  RoiProjector& operator=(const RoiProjector&) = delete;

  // Votes with one view. InvalidArgument naming the view (and polygon) for an invalid
  // camera, a non-finite or non-unit pose, a polygon with fewer than 3 or non-finite
  // vertices, or an ROI id <= 0; nothing is voted then.
  absl::Status AddView(const RoiView& view);

  // The labels from the votes so far, with `manual` applied on top (later entries win
  // where manual ROIs overlap). InvalidArgument naming the manual ROI for a face id out of
  // range, an empty or inverted box, a polygon with fewer than 3 vertices, no area or not
  // planar within its thickness, a thickness <= 0, or an ROI id <= 0.
  absl::StatusOr<RoiProjectionResult> Finish(const std::vector<ManualRoi3d>& manual) const;

 private:
  struct Impl;
  explicit RoiProjector(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Per ROI id in `face_roi` (-1 = none): faces, area, area-weighted centroid and the
// connected components (faces sharing a vertex), by id; components largest area first.
std::vector<Roi3d> SummarizeRois(const TriangleMesh& mesh, const std::vector<int>& face_roi);

// The faces of `mesh` (centroids) that `manual` covers. Validates `manual` as Finish does.
absl::StatusOr<std::vector<int>> FacesOfManualRoi(const TriangleMesh& mesh, const ManualRoi3d& manual);

// Crossing-number test; points on the boundary may fall either way.
bool PointInPolygon(const std::vector<Eigen::Vector2d>& polygon, const Eigen::Vector2d& point);

}  // namespace a3d::roi

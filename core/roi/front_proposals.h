#pragma once
// Package fronts the mesh proposes, and which reference a front shows (detect-rois' front
// search, docs/rois.md). SIFT never finds many packages: small in every frame, seen along
// the aisle at 70 degrees and more, or of a texture it matches badly. Their fronts are
// still in the mesh: on a shelf they stand side by side in one vertical plane, separated
// by gaps that reach deeper and with tops at different heights. So
//   1. planes: the mesh's vertical faces vote by their normal's direction (2 degrees) and
//      offset (1 cm), weighted by area; each peak, refined on its faces, is one plane;
//   2. fronts: a plane's faces are rasterized in its own (right, up) grid; an opening
//      removes strips thinner than a package (board edges); each connected region is cut
//      at columns that are mostly empty (gaps) and where its top edge steps; the pieces,
//      and runs of up to a few neighbouring pieces (a cut too many), are the proposals;
//   3. matching: each reference is put onto a proposal's front, warped into the frames that
//      see it (as placement_appearance.h does) and correlated with them; the edges of the
//      best references are moved (steepest ascent, 1 then 0.5 cm) while the correlation
//      rises (the mesh's edges are a voxel off); a front shows a reference when the mean
//      correlation of the texture is high and clearly above that of every other ROI's
//      reference, rivals within the margin contested on the pixels where they differ.
// "up" is the scan's: cameras are held upright, so the mean of their image-up directions.
// The mesh's faces must be counter-clockwise seen from outside (TriangleMesh's convention;
// a fused mesh's normals face the scanner), or a front's left and right are swapped.
//
// Hand-written: PCL segments planes (RANSAC, region growing) but not a plane's faces into
// package-sized rectangles; OpenCV provides the raster operations used here.

#include <array>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/camera/camera.h"
#include "core/features/features.h"
#include "core/geometry/rigid3.h"
#include "core/mesh/triangle_mesh.h"

namespace a3d::roi {

struct FrontProposalOptions {
  double cell_m = 0.01;                 // the planes' raster
  double max_normal_tilt_deg = 12;      // faces whose normal is within this of horizontal vote
  // A plane's faces lie within this of it. A shelf board's edge, a centimetre in front of the
  // packages on it, joins their plane, and a front's bottom may then lie up to its height
  // (2 cm) too low: MatchFront's edge refinement takes that back. At 0.8 cm the packages'
  // fronts of a fused mesh were cut in parts (on a3d-sim small, 4 views per front: 20
  // placements found instead of 26, docs/benchmarks.md).
  double plane_tolerance_m = 0.015;
  double min_plane_area_m2 = 0.15;      // smaller planes are left out
  int max_planes = 64;
  double min_strip_m = 0.04;            // strips of a plane this thin or thinner (board edges) are removed
  double gap_fill_share = 0.5;          // a column filled less than this share of its region's height is a gap
  double top_step_m = 0.02;             // a front is cut where its top edge steps by this much
  // Fronts of other sizes are not proposed; under 8 cm a front is a few cells of the raster.
  double min_width_m = 0.08, max_width_m = 0.6;
  double min_height_m = 0.08, max_height_m = 0.8;
  int max_pieces_joined = 3;

  absl::Status Validate() const;
};

struct FrontProposal {
  int plane = 0;
  Eigen::Vector3d origin_world = Eigen::Vector3d::Zero();  // the plane's point at (right, up) = (0, 0)
  Eigen::Vector3d right_world = Eigen::Vector3d::UnitX();  // unit, in the plane, to the right seen from the front
  Eigen::Vector3d up_world = Eigen::Vector3d::UnitZ();     // unit, in the plane
  double left_m = 0, right_m = 0, bottom_m = 0, top_m = 0;  // the front's edges in those coordinates

  // Top-left, top-right, bottom-right, bottom-left seen from the front (RoiPlacement's
  // order: a reference's corners).
  std::array<Eigen::Vector3d, 4> Corners() const;
};

struct FrontProposalStats {
  int planes = 0;
  int regions = 0;
  int pieces = 0;
};

// The mesh's proposed fronts, plane by plane, left to right. `up_world` need not be unit.
// InvalidArgument for invalid options or a zero up.
absl::StatusOr<std::vector<FrontProposal>> ProposeFronts(const TriangleMesh& mesh, const Eigen::Vector3d& up_world,
                                                         const FrontProposalOptions& options,
                                                         FrontProposalStats* stats = nullptr);

// The mean image-up direction (-y of the camera) of the poses, normalized; zero when there
// are none.
Eigen::Vector3d MeanCameraUp(const std::vector<Rigid3d>& world_from_cameras);

// One view of a proposal: a frame (grey, and colour for the look-alike contest), its camera
// and pose, and the front's visible outline in it (RoiPlacementFinder::Outlines). The images
// may be a crop of the frame around the outline: its pixel (0, 0) is the frame's pixel
// crop_origin_px, and outline_px is in the crop's pixels.
struct FrontView {
  const features::GrayImage* frame = nullptr;
  const features::RgbImage* frame_rgb = nullptr;
  const Camera* camera = nullptr;
  Rigid3d world_from_camera;
  std::vector<Eigen::Vector2d> outline_px;
  Eigen::Vector2d crop_origin_px = Eigen::Vector2d::Zero();
};

// The references to match: grey for the correlation, colour for the look-alike contest (a
// variant may differ from its original in hue alone), and each one's ROI id (a part of the
// same ROI is no rival).
struct FrontReferences {
  std::vector<features::GrayImage> grey;
  std::vector<const features::RgbImage*> rgb;
  std::vector<int> roi_id;
};

struct FrontMatchOptions {
  // The best reference's mean correlation over the views (of the texture, below) must reach
  // this, and clear every other ROI's reference by the margin.
  double min_ncc = 0.6;
  // The correlation is of the texture: both sides lose their local mean at this share of
  // the outline's size (the square root of its area in pixels; placement_appearance.h).
  double high_pass_fraction = 0.1;
  double margin = 0.1;
  double refine_from_ncc = 0.3;  // references correlating this well get their edges moved
  int refine_references = 3;     // that many, the best first (by the plain correlation)
  double refine_step_m = 0.01;  // then half of it
  int refine_max_steps = 6;      // moves by a step, per step size
  // Other ROIs' references within the margin of the best (look-alikes, designs alike on the
  // whole) are compared with it on the pixels where they differ in colour (by 60 levels
  // summed over RGB, at least min_differing_pixels of them in view), each after one gain
  // and offset for the light: the winner's error must be this share below the other's (as
  // roi_detection.h's contest).
  double lookalike_min_relative_margin = 0.1;
  int min_differing_pixels = 50;
  double refine_max_shift_m = 0.02;  // an edge moves at most this far from the mesh's
};

struct FrontMatch {
  int reference = -1;         // index into the references; -1: none
  int best = -1;              // the best reference, accepted or not
  double ncc = 0;             // its mean correlation of the texture, after refinement
  int runner_up = -1;         // the best reference of another ROI
  double runner_up_ncc = -1;
  FrontProposal front;        // with the refined edges
  int views = 0;              // views compared
  int references_compared = 0;
};

// The reference the proposal's front shows, or reference -1 when none reaches min_ncc with
// the margin, or a look-alike contest is undecided. A reference's image is put onto the
// whole front (stretched as a package's print is), top to top.
FrontMatch MatchFront(const FrontProposal& proposal, const std::vector<FrontView>& views,
                      const FrontReferences& references, const FrontMatchOptions& options);

}  // namespace a3d::roi

#pragma once
// 2D ROI detection (issue 8, stage detect-rois; paper section 3, "Automated 3D Annotation of
// Regions of Interest"): every reference image of every ROI is searched for in a video frame
// with SIFT, Lowe's ratio test and a RANSAC homography; the polygon (the reference's corners
// through the homography) must be plausible; look-alike references compete for the place and
// the one whose colours explain the frame best wins; a detection whose transform disagrees
// with that of the same ROI in nearby frames is dropped (the paper's temporal filter).
//
// Why by hand: OpenCV gives SIFT, FLANN, findHomography and warpPerspective; the detector
// around them (one index for all references with a per-reference ratio test, several
// instances per reference, the look-alike contest and the temporal check) is specific to this
// task and exists in no library we can use.

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/LU>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/features/features.h"
#include "core/roi/roi_definitions.h"

namespace a3d::roi {

// One part of one ROI as the lab gave it: an image of the package front, logo or sign.
struct RoiReference {
  int roi_id = 0;
  int part = 0;
  std::string name;  // for messages
  features::RgbImage image;
};

// Every part of every definition with its image read; InvalidArgument naming the ROI, its
// name and part when an image cannot be read.
absl::StatusOr<std::vector<RoiReference>> LoadRoiReferences(const std::vector<RoiDefinition>& definitions);

struct RoiDetectorOptions {
  // SIFT. References are scaled so their longer side is reference_size_px (texture detail the
  // frame can show; a 2000 px logo scan would otherwise give features no frame sees).
  int reference_size_px = 480;
  int reference_max_features = 1000;
  int frame_max_features = 6000;
  // Affine simulation (ASIFT's idea, horizontal only): the reference's features are also taken
  // from copies compressed horizontally by these factors (tilt t = a view 1/cos(t) off the
  // normal: 2 = 60 deg, 3.5 = 73 deg), as a package looks from along the aisle. The first must be 1.
  std::vector<double> simulated_tilts = {1.0, 2.0, 3.5};
  double contrast_threshold = 0.03;
  // Matching: the k nearest reference descriptors of each frame descriptor (one FLANN index
  // for all references); for each reference among them the ratio test compares its nearest
  // with its own second nearest, so look-alike references do not cancel each other out.
  int neighbours = 8;
  double ratio = 0.8;
  // Homography: RANSAC reprojection threshold in frame pixels; instances per reference are
  // found one after the other, removing the inliers of each.
  double ransac_threshold_px = 5.0;
  int min_inliers = 12;
  double min_inlier_share = 0.2;  // of the reference's matches left for this instance
  int max_instances_per_reference = 6;
  // Polygon sanity: convex, area, interior angles, and the sides' ratio against the
  // reference's aspect (a package seen very obliquely is not matched reliably anyway).
  double min_area_px = 900;
  double max_area_fraction = 0.9;  // of the frame
  double min_angle_deg = 35;
  double max_angle_deg = 145;
  double max_aspect_change = 4.0;  // (width/height in the frame) / (in the reference), or inverse
  // Look-alikes: detections of different references whose polygons overlap by more than this
  // IoU compete (see lookalike_min_relative_margin); the colours are compared with one gain
  // and offset for all channels, so a shifted hue is not explained away; only the winner stays.
  double lookalike_iou = 0.3;
  // References of the same size (a look-alike made from one design) are compared on the
  // pixels where they differ: the frame's error against one must be this share below the
  // other's; references of different sizes by the global agreement (score), which must differ
  // by lookalike_min_margin. Otherwise the colours cannot tell them apart (what differs is out
  // of view) and neither is kept.
  double lookalike_min_relative_margin = 0.1;
  double lookalike_min_margin = 0.003;
  int appearance_size_px = 96;
  // Temporal filter (the paper's): the same ROI part detected in a frame within
  // temporal_window_s must be where the frame-to-frame motion of that image region puts it,
  // corners within temporal_max_corner_error (a share of the polygon's diagonal). Detections
  // contradicted by every neighbour that can be checked are dropped; with
  // require_temporal_support, so is a detection that no neighbour confirms when a frame lies
  // within temporal_support_window_s of it. Only such close frames can be expected to show
  // the package again from nearly the same view: with HD frames 1 s apart (`paper`) the rule
  // would drop a third of the true detections and, project-rois needing two views anyway,
  // no wrong face (docs/benchmarks.md, issue 8).
  double temporal_window_s = 1.5;
  double temporal_support_window_s = 0.5;
  double temporal_max_corner_error = 0.15;
  bool require_temporal_support = true;
  // A reference with too few SIFT features to be found (a plain colour, a soft gradient) is
  // left out and named in skipped_references() instead of failing the whole detector (its
  // ROI can still be drawn by hand). At least one reference must remain.
  bool skip_featureless_references = true;

  absl::Status Validate() const;
};

// Why a candidate was dropped; kNone for kept detections.
enum class RejectionReason { kNone, kPolygon, kLookalike, kTemporal };
const char* RejectionReasonName(RejectionReason reason);  // "", "polygon", "lookalike", "temporal"

struct RoiDetection {
  int roi_id = 0;
  int part = 0;
  int reference_index = 0;  // into the detector's references
  int reference_width = 0;  // of the reference image as given, pixels
  int reference_height = 0;
  double score = 0;         // appearance agreement in [0, 1] (1 = the colours match exactly)
  int inliers = 0;
  // frame_px = H * reference_px (homogeneous; reference pixels of the image as given), both
  // with pixel centres at integer coordinates.
  Eigen::Matrix3d frame_from_reference = Eigen::Matrix3d::Identity();
  // The reference's outer corners in the frame, clipped to the frame; 3 or more vertices.
  // In the camera's pixel coordinates (pixel (c, r) spans c +- 0.5, r +- 0.5), as
  // a3d-eval's roi2d.csv.
  std::vector<Eigen::Vector2d> polygon_px;
  RejectionReason rejection = RejectionReason::kNone;
};

// One frame's detections together with what the temporal filter needs of the frame.
struct FrameDetections {
  int64_t frame_index = 0;
  int64_t timestamp_ns = 0;
  std::vector<RoiDetection> detections;  // kept and rejected
  // The frame's SIFT keypoints and descriptors (kept for the temporal filter).
  features::FrameFeatures features;
};

class RoiDetector {
 public:
  // Extracts the references' features and builds the index. InvalidArgument naming the
  // reference for an empty or featureless image, duplicate (roi_id, part), bad options.
  static absl::StatusOr<std::unique_ptr<RoiDetector>> Create(std::vector<RoiReference> references,
                                                             const RoiDetectorOptions& options);
  ~RoiDetector();

  // Candidates in one frame: kept detections and those rejected for their polygon or as the
  // losing look-alike (the temporal filter runs over a sequence, FilterTemporally).
  absl::StatusOr<FrameDetections> Detect(const features::RgbImage& frame, int64_t frame_index,
                                         int64_t timestamp_ns) const;

  const std::vector<RoiReference>& references() const;
  const RoiDetectorOptions& options() const;
  // Why each left-out reference was left out (skip_featureless_references).
  const std::vector<std::string>& skipped_references() const;

 private:
  struct Impl;
  explicit RoiDetector(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Polygon sanity of a homography for a reference of the given size (pixels); kNone when
// plausible. Exposed for tests.
RejectionReason CheckPolygon(const Eigen::Matrix3d& frame_from_reference, int reference_width,
                             int reference_height, int frame_width, int frame_height,
                             const RoiDetectorOptions& options);

// The paper's temporal filter: marks the kept detections of frames [begin, end) that the
// frames within temporal_window_s contradict (or, with require_temporal_support, do not
// confirm) as kTemporal; every frame of `frames` may serve as a neighbour (so a long video
// can be decided in a sliding window). Frames need their features (Detect keeps them).
// Deciding a frame again gives the same answer.
void FilterTemporally(const RoiDetectorOptions& options, std::vector<FrameDetections>* frames, size_t begin = 0,
                      size_t end = static_cast<size_t>(-1));

// Intersection over union of two convex polygons (either orientation); 0 when either has no
// area. The look-alike contest's overlap; detect-rois' test of a propagated outline against
// a frame's detections.
double ConvexPolygonIou(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b);

}  // namespace a3d::roi

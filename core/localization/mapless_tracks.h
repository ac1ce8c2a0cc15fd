#pragma once
// Corners of the glasses' video followed from frame to frame and triangulated from the
// localized poses of the frames that saw them: the localizer's bridge through places the
// scan never looked at (a participant walking along the shop's end looks along it; the
// scanner walked the other way). While the model's landmarks track, these points are only
// built; when they run out, the pose is refined on these points instead, so the camera stays
// localized, in the model's frame and at its scale, until the model's landmarks come back
// into view (paper section 5: "tracking ... across uncharted areas").
//
// A point is triangulated (midpoint of the two rays) once the rays from its first
// observation and the current frame are at least min_parallax_deg apart, and re-triangulated
// as the baseline grows until max_parallax_deg; a point the current pose reprojects farther
// than max_reprojection_px from its track is dropped.

#include <optional>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/camera/camera.h"
#include "core/geometry/rigid3.h"

namespace a3d::localization {

struct MaplessTrackOptions {
  int max_tracks = 200;
  int replenish_below = 140;      // detect new corners when fewer tracks remain
  int min_corner_distance_px = 24;
  double corner_quality = 0.01;   // cv::goodFeaturesToTrack's qualityLevel
  double min_parallax_deg = 3.0;
  double max_parallax_deg = 15.0;  // re-triangulated until the rays are this far apart
  double max_reprojection_px = 3.0;
  double min_depth_m = 0.2;
  double max_depth_m = 15.0;
  int klt_window_px = 21;
  int klt_pyramid_levels = 3;
  // A flowed patch whose mean absolute grey difference to its source is larger has not been
  // found: the flow reports success for a patch it moved onto blank wall or into a smear.
  double max_flow_error = 20;
};

// A triangulated track in the current frame: 2D-3D correspondence for pose refinement.
struct MaplessPoint {
  int track = 0;  // index for MaplessTracks::Update's outliers
  Eigen::Vector2d pixel;
  Eigen::Vector3d point_world;
};

class MaplessTracks {
 public:
  MaplessTracks(const Camera& camera, const MaplessTrackOptions& options) : camera_(camera), options_(options) {}

  // Follows the tracks from the previous frame's pyramid into this one's (both from
  // cv::buildOpticalFlowPyramid with the same window and levels). Triangulated tracks start
  // where `predicted_world_from_camera` projects them. Tracks the flow loses are dropped.
  void Flow(const std::vector<cv::Mat>& previous_pyramid, const std::vector<cv::Mat>& pyramid,
            const Rigid3d& predicted_world_from_camera);

  // The triangulated tracks at their pixels in the current frame.
  std::vector<MaplessPoint> Triangulated() const;

  // The frame's pose is known: drops `outlier_tracks` (indices from Triangulated) and the
  // tracks the pose does not explain, triangulates the others, and detects new corners in
  // `image` (8-bit gray, the full frame) where few tracks remain.
  void Update(const cv::Mat& image, const Rigid3d& world_from_camera, const std::vector<int>& outlier_tracks);

  void Clear() { tracks_.clear(); }
  int size() const { return static_cast<int>(tracks_.size()); }

 private:
  struct Track {
    cv::Point2f pixel;               // in the last frame flowed into
    Eigen::Vector3d first_centre_world;
    Eigen::Vector3d first_ray_world;  // unit
    double parallax_deg = 0;          // of the current triangulation
    std::optional<Eigen::Vector3d> point_world;
  };

  std::optional<Eigen::Vector3d> RayWorld(const cv::Point2f& pixel, const Rigid3d& world_from_camera) const;
  void Triangulate(Track& track, const Rigid3d& world_from_camera) const;
  bool Explained(const Track& track, const Rigid3d& camera_from_world) const;
  void Replenish(const cv::Mat& image, const Rigid3d& world_from_camera);

  Camera camera_;
  MaplessTrackOptions options_;
  std::vector<Track> tracks_;
};

}  // namespace a3d::localization

#pragma once
// Matching a frame's keypoints to known 3D points around a pose prior (the localizer's
// guided search, LocalizerOptions::guided_search): each point is projected through the
// scene camera's model and matched only to the keypoints within radius_px of where it lands,
// the ratio test deciding among those. The shops' packages repeat across the aisles, so
// against every landmark of the view a frame's descriptors mostly fail the ratio test or
// find a look-alike (on the sim's paper shop 14-23 of 220 such matches were true in oblique
// shelf views); a pose known to a degree or two narrows each landmark to a few keypoints.
// Written here: OpenCV's matchers take a mask per query, not a window per projected point.

#include <vector>

#include <Eigen/Core>

#include "core/camera/camera.h"
#include "core/features/features.h"
#include "core/geometry/rigid3.h"

namespace a3d::localization {

struct GuidedMatchOptions {
  double radius_px = 24;      // around the point's projection, full-frame pixels
  double ratio = 0.8;         // best distance below ratio x second best within the window
  // A point with one keypoint in reach is matched only this close; with two or more, this
  // and the ratio test (8-bit SIFT rows, whose norm is about 512).
  double max_distance = 250;
  double min_depth_m = 0.2;   // points nearer the camera (or behind it) are not projected
};

struct GuidedMatch {
  int keypoint = 0;  // index into the frame's keypoints
  int point = 0;     // index into the points
  double distance = 0;
};

// One match per keypoint at most (a keypoint claimed by several points goes to the nearest
// descriptor) and per point. `point_descriptors` holds one row per point.
std::vector<GuidedMatch> MatchAroundPose(const features::FrameFeatures& frame, const Camera& camera,
                                         const Rigid3d& world_from_camera_prior,
                                         const std::vector<Eigen::Vector3d>& points_world,
                                         const features::Descriptors& point_descriptors,
                                         const GuidedMatchOptions& options);

}  // namespace a3d::localization

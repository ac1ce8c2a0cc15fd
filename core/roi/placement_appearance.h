#pragma once
// Does a frame show a reference where a placement says it is? (detect-rois' confirmation of
// placements detected in one frame only, docs/rois.md.) SIFT finds a package in a frame or
// two at most when it is small or seen obliquely, and a placement needs detections in two
// frames, so one wrong detection makes none. A placement detected once can still be checked
// in the other frames that show it: its quad, projected with the frame's pose, gives the
// homography that takes the reference into the frame, and the warped reference must then
// correlate with the frame's pixels over the placement's visible outline, and clearly better
// than every look-alike reference (one of the same size) warped the same way.
//
// Written on OpenCV's warpPerspective; the normalized cross-correlation over a polygon mask
// is a few lines (cv::matchTemplate has no polygon mask).

#include <array>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "core/camera/camera.h"
#include "core/features/features.h"
#include "core/geometry/rigid3.h"

namespace a3d::roi {

// frame_px = H * reference_px for a reference of width x height pixels whose outer corners
// (-0.5, -0.5) ... (width - 0.5, height - 0.5) lie at `corners_world` (top-left, top-right,
// bottom-right, bottom-left), seen by `camera` at `world_from_camera`. nullopt when a corner
// does not project (behind the camera) or three are collinear in the image. Exact for a
// pinhole camera; for a distorted one the homography of the projected corners.
std::optional<Eigen::Matrix3d> FrameFromReference(const Camera& camera, const Rigid3d& world_from_camera,
                                                  const std::array<Eigen::Vector3d, 4>& corners_world, int width,
                                                  int height);

// The image in grey (OpenCV's weights).
features::GrayImage GreyOf(const features::RgbImage& image);

// The normalized cross-correlation, in [-1, 1], between the grey `reference` warped into the
// frame by frame_from_reference and the grey `frame`, over the frame pixels inside the convex
// `polygon_px`. nullopt when fewer than min_pixels pixels are inside, or either side is flat
// there (no texture to compare). With high_pass_sigma_px > 0 both sides first lose their
// Gaussian-weighted mean over the polygon at that scale: what is correlated is the texture,
// not a brightness gradient across the polygon (which a reference bright at the top and
// dark below shares with the shadowed top of many a shelf).
std::optional<double> ReferenceCorrelation(const features::GrayImage& frame, const features::GrayImage& reference,
                                           const Eigen::Matrix3d& frame_from_reference,
                                           const std::vector<Eigen::Vector2d>& polygon_px, int min_pixels = 400,
                                           double high_pass_sigma_px = 0);

}  // namespace a3d::roi

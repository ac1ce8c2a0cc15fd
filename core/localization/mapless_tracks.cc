#include "core/localization/mapless_tracks.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

namespace a3d::localization {

void MaplessTracks::Flow(const std::vector<cv::Mat>& previous_pyramid, const std::vector<cv::Mat>& pyramid,
                         const Rigid3d& predicted_world_from_camera) {
  if (tracks_.empty() || previous_pyramid.empty()) {
    tracks_.clear();
    return;
  }
  const Rigid3d camera_from_world = predicted_world_from_camera.Inverse();
  std::vector<cv::Point2f> from, to;
  for (const Track& track : tracks_) {
    from.push_back(track.pixel);
    std::optional<Eigen::Vector2d> guess;
    if (track.point_world) guess = camera_.Project(camera_from_world * *track.point_world);
    to.push_back(guess ? cv::Point2f(static_cast<float>(guess->x()), static_cast<float>(guess->y())) : track.pixel);
  }
  std::vector<uchar> status;
  std::vector<float> error;
  cv::calcOpticalFlowPyrLK(previous_pyramid, pyramid, from, to, status, error,
                           cv::Size(options_.klt_window_px, options_.klt_window_px), options_.klt_pyramid_levels,
                           cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.03),
                           cv::OPTFLOW_USE_INITIAL_FLOW);
  std::vector<Track> kept;
  for (size_t i = 0; i < tracks_.size(); ++i) {
    if (!status[i] || error[i] > options_.max_flow_error || !camera_.IsInImage(Eigen::Vector2d(to[i].x, to[i].y))) continue;
    kept.push_back(tracks_[i]);
    kept.back().pixel = to[i];
  }
  tracks_ = std::move(kept);
}

std::vector<MaplessPoint> MaplessTracks::Triangulated() const {
  std::vector<MaplessPoint> points;
  for (size_t i = 0; i < tracks_.size(); ++i) {
    if (!tracks_[i].point_world) continue;
    points.push_back({static_cast<int>(i), Eigen::Vector2d(tracks_[i].pixel.x, tracks_[i].pixel.y), *tracks_[i].point_world});
  }
  return points;
}

std::optional<Eigen::Vector3d> MaplessTracks::RayWorld(const cv::Point2f& pixel, const Rigid3d& world_from_camera) const {
  const std::optional<Eigen::Vector3d> ray = camera_.PixelToRay(Eigen::Vector2d(pixel.x, pixel.y));
  if (!ray || ray->z() < 0.05) return std::nullopt;
  return (world_from_camera.rotation * *ray).normalized();
}

// Midpoint of the closest points of the first ray and the current one, when the rays are
// far enough apart and the point lies in front of both cameras.
void MaplessTracks::Triangulate(Track& track, const Rigid3d& world_from_camera) const {
  if (track.point_world && track.parallax_deg >= options_.max_parallax_deg) return;
  const std::optional<Eigen::Vector3d> ray = RayWorld(track.pixel, world_from_camera);
  if (!ray) return;
  const double parallax_deg = std::acos(std::clamp(ray->dot(track.first_ray_world), -1.0, 1.0)) * 180 / M_PI;
  if (parallax_deg < options_.min_parallax_deg || parallax_deg <= track.parallax_deg) return;
  // c1 + s d1 ~ c2 + t d2, least squares in (s, t).
  const Eigen::Vector3d& d1 = track.first_ray_world;
  const Eigen::Vector3d& d2 = *ray;
  const Eigen::Vector3d w = track.first_centre_world - world_from_camera.translation;
  const double b = d1.dot(d2), d = d1.dot(w), e = d2.dot(w);
  const double denominator = 1 - b * b;
  if (denominator < 1e-9) return;
  const double s = (b * e - d) / denominator, t = (e - b * d) / denominator;
  if (s < options_.min_depth_m || t < options_.min_depth_m || s > options_.max_depth_m || t > options_.max_depth_m) return;
  track.point_world = 0.5 * (track.first_centre_world + s * d1 + world_from_camera.translation + t * d2);
  track.parallax_deg = parallax_deg;
}

bool MaplessTracks::Explained(const Track& track, const Rigid3d& camera_from_world) const {
  const Eigen::Vector3d point_camera = camera_from_world * *track.point_world;
  if (point_camera.z() < options_.min_depth_m) return false;
  const std::optional<Eigen::Vector2d> pixel = camera_.Project(point_camera);
  return pixel && (*pixel - Eigen::Vector2d(track.pixel.x, track.pixel.y)).norm() <= options_.max_reprojection_px;
}

void MaplessTracks::Update(const cv::Mat& image, const Rigid3d& world_from_camera, const std::vector<int>& outlier_tracks) {
  std::vector<bool> outlier(tracks_.size(), false);
  for (int index : outlier_tracks) {
    if (index >= 0 && index < static_cast<int>(outlier.size())) outlier[index] = true;
  }
  const Rigid3d camera_from_world = world_from_camera.Inverse();
  std::vector<Track> kept;
  for (size_t i = 0; i < tracks_.size(); ++i) {
    Track& track = tracks_[i];
    if (outlier[i]) continue;
    Triangulate(track, world_from_camera);
    if (track.point_world && !Explained(track, camera_from_world)) continue;
    kept.push_back(track);
  }
  tracks_ = std::move(kept);
  if (static_cast<int>(tracks_.size()) < options_.replenish_below) Replenish(image, world_from_camera);
}

// New corners away from the tracks there are, up to max_tracks.
void MaplessTracks::Replenish(const cv::Mat& image, const Rigid3d& world_from_camera) {
  const int wanted = options_.max_tracks - static_cast<int>(tracks_.size());
  if (wanted <= 0) return;
  // Found on the half-size frame (a quarter of the cost, which mattered at 24 fps: the bridge
  // runs on every frame); the flow then follows them at full size.
  cv::Mat half;
  cv::resize(image, half, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  const int half_distance_px = std::max(1, options_.min_corner_distance_px / 2);
  cv::Mat mask(half.size(), CV_8UC1, cv::Scalar(255));
  for (const Track& track : tracks_) cv::circle(mask, track.pixel * 0.5f, half_distance_px, cv::Scalar(0), -1);
  std::vector<cv::Point2f> corners;
  cv::goodFeaturesToTrack(half, corners, wanted, options_.corner_quality, half_distance_px, mask);
  for (cv::Point2f& corner : corners) corner = (corner + cv::Point2f(0.5f, 0.5f)) * 2.0f - cv::Point2f(0.5f, 0.5f);
  for (const cv::Point2f& corner : corners) {
    const std::optional<Eigen::Vector3d> ray = RayWorld(corner, world_from_camera);
    if (!ray) continue;
    Track track;
    track.pixel = corner;
    track.first_centre_world = world_from_camera.translation;
    track.first_ray_world = *ray;
    tracks_.push_back(track);
  }
}

}  // namespace a3d::localization

#include "core/slam/pnp.h"

#include <algorithm>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>

namespace a3d::slam {

std::optional<PnpEstimate> PnpRansac(const std::vector<Eigen::Vector3d>& points_world,
                                     const std::vector<PointObservation>& observations, double focal_px,
                                     double threshold_px, int min_inliers, int iterations) {
  if (points_world.size() != observations.size()) return std::nullopt;
  if (static_cast<int>(points_world.size()) < std::max(4, min_inliers)) return std::nullopt;
  std::vector<cv::Point3d> object_points;
  std::vector<cv::Point2d> image_points;
  object_points.reserve(points_world.size());
  image_points.reserve(points_world.size());
  for (size_t i = 0; i < points_world.size(); ++i) {
    object_points.emplace_back(points_world[i].x(), points_world[i].y(), points_world[i].z());
    image_points.emplace_back(observations[i].normalized.x(), observations[i].normalized.y());
  }
  cv::Mat rvec, tvec;
  std::vector<int> inliers;
  try {
    if (!cv::solvePnPRansac(object_points, image_points, cv::Mat::eye(3, 3, CV_64F), cv::noArray(), rvec, tvec, false,
                            iterations, threshold_px / focal_px, 0.999, inliers, cv::SOLVEPNP_AP3P)) {
      return std::nullopt;
    }
  } catch (const cv::Exception&) {
    return std::nullopt;
  }
  if (static_cast<int>(inliers.size()) < min_inliers) return std::nullopt;
  cv::Mat rotation_cv;
  cv::Rodrigues(rvec, rotation_cv);
  Eigen::Matrix3d rotation;
  cv::cv2eigen(rotation_cv, rotation);
  const Rigid3d camera_from_world(Eigen::Quaterniond(rotation),
                                  Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)));
  PnpEstimate estimate{camera_from_world.Inverse(), std::vector<bool>(points_world.size(), false)};
  for (int index : inliers) estimate.inlier[index] = true;
  return estimate;
}

}  // namespace a3d::slam

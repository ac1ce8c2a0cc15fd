#include "core/roi/placement_appearance.h"

#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace a3d::roi {
namespace {

cv::Mat View(const features::GrayImage& image) {
  return cv::Mat(image.height, image.width, CV_8UC1, const_cast<uint8_t*>(image.pixels.data()));
}

// The image minus its Gaussian-weighted mean over the mask's pixels (normalized convolution,
// so what lies outside the mask does not leak in), as floats.
cv::Mat HighPassInside(const cv::Mat& image, const cv::Mat& mask, double sigma_px) {
  cv::Mat values, weights, mean_values, mean_weights;
  image.convertTo(values, CV_32F);
  mask.convertTo(weights, CV_32F, 1.0 / 255);
  values = values.mul(weights);
  cv::GaussianBlur(values, mean_values, cv::Size(0, 0), sigma_px);
  cv::GaussianBlur(weights, mean_weights, cv::Size(0, 0), sigma_px);
  cv::Mat local_mean = mean_values / cv::max(mean_weights, 1e-6);
  cv::Mat out;
  image.convertTo(out, CV_32F);
  return out - local_mean;
}

}  // namespace

features::GrayImage GreyOf(const features::RgbImage& image) {
  features::GrayImage out{image.width, image.height, std::vector<uint8_t>(static_cast<size_t>(image.width) * image.height)};
  if (out.pixels.empty()) return out;
  const cv::Mat rgb(image.height, image.width, CV_8UC3, const_cast<uint8_t*>(image.rgb.data()));
  cv::Mat grey(image.height, image.width, CV_8UC1, out.pixels.data());
  cv::cvtColor(rgb, grey, cv::COLOR_RGB2GRAY);
  return out;
}

std::optional<Eigen::Matrix3d> FrameFromReference(const Camera& camera, const Rigid3d& world_from_camera,
                                                  const std::array<Eigen::Vector3d, 4>& corners_world, int width,
                                                  int height) {
  const Rigid3d camera_from_world = world_from_camera.Inverse();
  const std::array<cv::Point2f, 4> reference = {cv::Point2f(-0.5f, -0.5f), cv::Point2f(width - 0.5f, -0.5f),
                                                cv::Point2f(width - 0.5f, height - 0.5f),
                                                cv::Point2f(-0.5f, height - 0.5f)};
  std::array<cv::Point2f, 4> frame;
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector3d p_camera = camera_from_world * corners_world[k];
    if (!(p_camera.z() > 1e-6)) return std::nullopt;
    const std::optional<Eigen::Vector2d> pixel = camera.Project(p_camera);
    if (!pixel) return std::nullopt;
    frame[k] = cv::Point2f(static_cast<float>(pixel->x()), static_cast<float>(pixel->y()));
  }
  // Three collinear corners make getPerspectiveTransform's system singular.
  for (int k = 0; k < 4; ++k) {
    const cv::Point2f a = frame[(k + 1) % 4] - frame[k], b = frame[(k + 2) % 4] - frame[k];
    if (std::abs(a.x * b.y - a.y * b.x) < 1e-3) return std::nullopt;
  }
  const cv::Mat h = cv::getPerspectiveTransform(reference.data(), frame.data());
  Eigen::Matrix3d out;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out(r, c) = h.at<double>(r, c);
  }
  return out;
}

std::optional<double> ReferenceCorrelation(const features::GrayImage& frame, const features::GrayImage& reference,
                                           const Eigen::Matrix3d& frame_from_reference,
                                           const std::vector<Eigen::Vector2d>& polygon_px, int min_pixels,
                                           double high_pass_sigma_px) {
  if (polygon_px.size() < 3 || frame.pixels.empty() || reference.pixels.empty()) return std::nullopt;
  // The polygon's bounding box in the frame, clipped: only that window is warped.
  double min_x = 1e18, min_y = 1e18, max_x = -1e18, max_y = -1e18;
  for (const Eigen::Vector2d& p : polygon_px) {
    min_x = std::min(min_x, p.x());
    min_y = std::min(min_y, p.y());
    max_x = std::max(max_x, p.x());
    max_y = std::max(max_y, p.y());
  }
  const int x0 = std::max(0, static_cast<int>(std::floor(min_x))), y0 = std::max(0, static_cast<int>(std::floor(min_y)));
  const int x1 = std::min(frame.width - 1, static_cast<int>(std::ceil(max_x)));
  const int y1 = std::min(frame.height - 1, static_cast<int>(std::ceil(max_y)));
  if (x1 < x0 || y1 < y0) return std::nullopt;
  const cv::Rect window(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
  cv::Mat mask = cv::Mat::zeros(window.size(), CV_8UC1);
  std::vector<cv::Point> polygon;
  for (const Eigen::Vector2d& p : polygon_px) {
    polygon.emplace_back(static_cast<int>(std::lround(p.x())) - x0, static_cast<int>(std::lround(p.y())) - y0);
  }
  cv::fillConvexPoly(mask, polygon, cv::Scalar(255));
  // The window's pixel (u, v) is frame pixel (u + x0, v + y0): shift the homography.
  cv::Mat h(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) h.at<double>(r, c) = frame_from_reference(r, c);
  }
  const cv::Mat shift = (cv::Mat_<double>(3, 3) << 1, 0, -x0, 0, 1, -y0, 0, 0, 1);
  cv::Mat warped, coverage;
  cv::warpPerspective(View(reference), warped, shift * h, window.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
  // Pixels the reference does not reach (the polygon lies inside the quad, but rounding)
  // are left out.
  cv::warpPerspective(cv::Mat(reference.height, reference.width, CV_8UC1, cv::Scalar(255)), coverage, shift * h,
                      window.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
  cv::bitwise_and(mask, coverage, mask);
  cv::Mat frame_window;
  if (high_pass_sigma_px > 0) {
    warped = HighPassInside(warped, mask, high_pass_sigma_px);
    frame_window = HighPassInside(View(frame)(window), mask, high_pass_sigma_px);
  } else {
    warped.convertTo(warped, CV_32F);
    View(frame)(window).convertTo(frame_window, CV_32F);
  }
  double sum_a = 0, sum_b = 0, sum_aa = 0, sum_bb = 0, sum_ab = 0;
  int n = 0;
  for (int v = 0; v < window.height; ++v) {
    const uint8_t* m = mask.ptr<uint8_t>(v);
    const float* a = warped.ptr<float>(v);
    const float* b = frame_window.ptr<float>(v);
    for (int u = 0; u < window.width; ++u) {
      if (!m[u]) continue;
      const double x = a[u], y = b[u];
      sum_a += x;
      sum_b += y;
      sum_aa += x * x;
      sum_bb += y * y;
      sum_ab += x * y;
      ++n;
    }
  }
  if (n < min_pixels) return std::nullopt;
  const double var_a = sum_aa - sum_a * sum_a / n, var_b = sum_bb - sum_b * sum_b / n;
  // Flat: a standard deviation under one grey level.
  if (var_a < n || var_b < n) return std::nullopt;
  return (sum_ab - sum_a * sum_b / n) / std::sqrt(var_a * var_b);
}

}  // namespace a3d::roi

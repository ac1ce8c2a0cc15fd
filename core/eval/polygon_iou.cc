#include "core/eval/polygon_iou.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace a3d {
namespace {

constexpr double kMaxRasterCells = 4e6;
constexpr double kMaxCellsPerPixel = 8.0;  // per axis: cells of 1/8 px for small polygons

std::vector<cv::Point2f> ToCv(const Polygon2d& polygon) {
  std::vector<cv::Point2f> points;
  points.reserve(polygon.size());
  for (const Eigen::Vector2d& p : polygon) points.emplace_back(p.x(), p.y());
  return points;
}

bool IsConvex(const Polygon2d& polygon) { return cv::isContourConvex(ToCv(polygon)); }

double ConvexIntersectionArea(const Polygon2d& a, const Polygon2d& b) {
  std::vector<cv::Point2f> intersection;
  return std::max(0.0f, cv::intersectConvexConvex(ToCv(a), ToCv(b), intersection, true));
}

// Fills `polygon` into `mask` after mapping p -> (p - origin) * scale; 8 fractional bits.
void FillPolygon(const Polygon2d& polygon, const Eigen::Vector2d& origin, double scale,
                 cv::Mat* mask) {
  constexpr int kShift = 8;
  std::vector<cv::Point> points;
  for (const Eigen::Vector2d& p : polygon) {
    const Eigen::Vector2d q = (p - origin) * scale * (1 << kShift);
    points.emplace_back(static_cast<int>(std::lround(q.x())), static_cast<int>(std::lround(q.y())));
  }
  const std::vector<std::vector<cv::Point>> polygons = {points};
  cv::fillPoly(*mask, polygons, cv::Scalar(1), cv::LINE_8, kShift);
}

double RasterIou(const Polygon2d& a, const Polygon2d& b) {
  Eigen::Vector2d lo = a.front();
  Eigen::Vector2d hi = a.front();
  for (const Polygon2d* polygon : {&a, &b}) {
    for (const Eigen::Vector2d& p : *polygon) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
  }
  const Eigen::Vector2d extent = (hi - lo).cwiseMax(1e-9);
  const double scale =
      std::min(kMaxCellsPerPixel, std::sqrt(kMaxRasterCells / (extent.x() * extent.y())));
  const int width = static_cast<int>(std::ceil(extent.x() * scale)) + 2;
  const int height = static_cast<int>(std::ceil(extent.y() * scale)) + 2;
  cv::Mat mask_a = cv::Mat::zeros(height, width, CV_8U);
  cv::Mat mask_b = cv::Mat::zeros(height, width, CV_8U);
  FillPolygon(a, lo, scale, &mask_a);
  FillPolygon(b, lo, scale, &mask_b);
  const double intersection = cv::countNonZero(mask_a & mask_b);
  const double union_cells = cv::countNonZero(mask_a | mask_b);
  return union_cells > 0 ? intersection / union_cells : 0.0;
}

}  // namespace

double PolygonArea(const Polygon2d& polygon) {
  if (polygon.size() < 3) return 0.0;
  double twice_area = 0.0;
  for (size_t i = 0; i < polygon.size(); ++i) {
    const Eigen::Vector2d& p = polygon[i];
    const Eigen::Vector2d& q = polygon[(i + 1) % polygon.size()];
    twice_area += p.x() * q.y() - q.x() * p.y();
  }
  return 0.5 * std::abs(twice_area);
}

double PolygonIou(const Polygon2d& a, const Polygon2d& b) {
  const double area_a = PolygonArea(a);
  const double area_b = PolygonArea(b);
  if (area_a <= 0.0 || area_b <= 0.0) return 0.0;
  if (a == b) return 1.0;
  if (!IsConvex(a) || !IsConvex(b)) return RasterIou(a, b);
  const double intersection = std::min({ConvexIntersectionArea(a, b), area_a, area_b});
  return intersection / (area_a + area_b - intersection);
}

}  // namespace a3d

#include "core/eval/roi2d_metrics.h"

#include "core/eval/polygon_iou.h"
#include "gtest/gtest.h"

namespace a3d {
namespace {

Polygon2d Square(double x, double y, double size) {
  return {{x, y}, {x + size, y}, {x + size, y + size}, {x, y + size}};
}

TEST(PolygonIouTest, ShiftedSquaresHaveTheAnalyticIou) {
  const Polygon2d square = Square(100, 100, 100);
  EXPECT_DOUBLE_EQ(PolygonIou(square, square), 1.0);
  EXPECT_NEAR(PolygonIou(square, Square(150, 100, 100)), 1.0 / 3.0, 1e-6);  // 5000 / 15000
  EXPECT_NEAR(PolygonIou(square, Square(150, 150, 100)), 1.0 / 7.0, 1e-6);  // 2500 / 17500
  EXPECT_NEAR(PolygonIou(square, Square(125, 125, 50)), 0.25, 1e-6);       // inside
  EXPECT_DOUBLE_EQ(PolygonIou(square, Square(300, 100, 100)), 0.0);
  Polygon2d clockwise = Square(150, 100, 100);
  std::reverse(clockwise.begin(), clockwise.end());
  EXPECT_NEAR(PolygonIou(square, clockwise), 1.0 / 3.0, 1e-6);
}

TEST(PolygonIouTest, NonConvexPolygonsAreRasterised) {
  // An L (3 of the 4 100x100 quadrants of a 200x200 square) against the full square: 3/4.
  const Polygon2d l_shape = {{0, 0}, {200, 0}, {200, 100}, {100, 100}, {100, 200}, {0, 200}};
  EXPECT_DOUBLE_EQ(PolygonArea(l_shape), 30000.0);
  EXPECT_NEAR(PolygonIou(l_shape, Square(0, 0, 200)), 0.75, 2e-3);
  EXPECT_NEAR(PolygonIou(l_shape, Square(100, 100, 100)), 0.0, 2e-3);
}

TEST(PolygonIouTest, DegeneratePolygonsHaveNoOverlap) {
  EXPECT_DOUBLE_EQ(PolygonIou({{0, 0}, {1, 1}}, Square(0, 0, 1)), 0.0);
  EXPECT_DOUBLE_EQ(PolygonIou({{0, 0}, {1, 1}, {2, 2}}, Square(0, 0, 2)), 0.0);
}

RoiPolygon At(int64_t frame, int roi, const Polygon2d& polygon) {
  return RoiPolygon{frame, frame * 1000, roi, polygon};
}

TEST(Roi2dMetricsTest, CountsTruePositivesPerFrameAndRoi) {
  const std::vector<RoiPolygon> truth = {At(0, 1, Square(0, 0, 100)), At(1, 1, Square(0, 0, 100)),
                                         At(1, 2, Square(300, 0, 100)), At(2, 2, Square(0, 0, 100))};
  const std::vector<RoiPolygon> detections = {
      At(0, 1, Square(0, 0, 100)),     // TP, IoU 1
      At(0, 1, Square(10, 0, 100)),    // duplicate of an already matched truth: FP
      At(1, 1, Square(50, 0, 100)),    // IoU 1/3 < 0.5: FP, truth missed
      At(1, 2, Square(320, 0, 100)),   // TP, IoU 80/120 = 2/3
      At(1, 3, Square(0, 0, 100)),     // an ROI not in the frame: FP
      At(2, 1, Square(0, 0, 100))};    // right place, wrong ROI: FP (and ROI 2 missed)
  const Roi2dMetrics metrics = ComputeRoi2dMetrics(truth, detections).value();
  EXPECT_EQ(metrics.all.true_positives, 2);
  EXPECT_DOUBLE_EQ(*metrics.all.Precision(), 2.0 / 6.0);
  EXPECT_DOUBLE_EQ(*metrics.all.Recall(), 2.0 / 4.0);
  EXPECT_NEAR(*metrics.all.Overlap(), (1.0 + 2.0 / 3.0) / 2.0, 1e-6);
  EXPECT_EQ(metrics.per_roi.at(1).detections, 4);
  EXPECT_EQ(metrics.per_roi.at(3).true_polygons, 0);
  EXPECT_FALSE(metrics.per_roi.at(3).Recall().has_value());
}

TEST(Roi2dMetricsTest, TruthAgainstItselfIsPerfect) {
  const std::vector<RoiPolygon> truth = {At(0, 1, Square(0, 0, 100)), At(0, 2, Square(7.5, 3, 41)),
                                         At(4, 1, {{1, 1}, {90, 3}, {60, 70}})};
  const Roi2dMetrics metrics = ComputeRoi2dMetrics(truth, truth).value();
  EXPECT_DOUBLE_EQ(*metrics.all.Precision(), 1.0);
  EXPECT_DOUBLE_EQ(*metrics.all.Recall(), 1.0);
  EXPECT_DOUBLE_EQ(*metrics.all.Overlap(), 1.0);
}

TEST(Roi2dMetricsTest, ThresholdIsAnOption) {
  const std::vector<RoiPolygon> truth = {At(0, 1, Square(0, 0, 100))};
  const std::vector<RoiPolygon> detections = {At(0, 1, Square(50, 0, 100))};
  Roi2dOptions options;
  options.min_iou = 0.3;
  EXPECT_EQ(ComputeRoi2dMetrics(truth, detections, options).value().all.true_positives, 1);
  options.min_iou = 0.0;
  EXPECT_FALSE(ComputeRoi2dMetrics(truth, detections, options).ok());
  EXPECT_FALSE(ComputeRoi2dMetrics({}, {}).value().all.Precision().has_value());
}

}  // namespace
}  // namespace a3d

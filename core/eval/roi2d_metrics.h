#pragma once
// 2D ROI detection against the true ROI polygons of the HD frames (docs/evaluation.md,
// "2D ROI detection"): a detection is a true positive when its polygon's IoU with the true
// polygon of the same roi_id in the same frame is >= min_iou (each true polygon matches
// at most one detection, best IoU first); precision = TP / detections, recall = TP / true
// polygons, overlap = mean IoU of the true positives.

#include <cstdint>
#include <map>
#include <optional>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/eval/result_tables.h"

namespace a3d {

struct Roi2dOptions {
  double min_iou = 0.5;
  absl::Status Validate() const;
};

struct DetectionCounts {
  int64_t detections = 0;
  int64_t true_polygons = 0;
  int64_t true_positives = 0;
  double iou_sum = 0.0;  // over true positives
  // nullopt when the denominator is 0.
  std::optional<double> Precision() const;
  std::optional<double> Recall() const;
  std::optional<double> Overlap() const;
};

struct Roi2dMetrics {
  DetectionCounts all;
  std::map<int, DetectionCounts> per_roi;  // every roi_id among detections or truth
};

absl::StatusOr<Roi2dMetrics> ComputeRoi2dMetrics(const std::vector<RoiPolygon>& truth,
                                                 const std::vector<RoiPolygon>& detections,
                                                 const Roi2dOptions& options = {});

}  // namespace a3d

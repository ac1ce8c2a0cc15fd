#include "core/eval/roi2d_metrics.h"

#include <algorithm>
#include <tuple>

#include "absl/strings/str_cat.h"
#include "core/eval/polygon_iou.h"
#include "core/util/status.h"

namespace a3d {
namespace {

using FrameRoi = std::pair<int64_t, int>;  // (frame_index, roi_id)

struct FrameRoiPolygons {
  std::vector<const Polygon2d*> truth;
  std::vector<const Polygon2d*> detections;
};

// Greedy one-to-one matching by decreasing IoU; adds TPs and their IoUs to `counts`.
void MatchPolygons(const FrameRoiPolygons& group, double min_iou, DetectionCounts* counts) {
  std::vector<std::tuple<double, size_t, size_t>> candidates;  // (iou, truth, detection)
  for (size_t t = 0; t < group.truth.size(); ++t) {
    for (size_t d = 0; d < group.detections.size(); ++d) {
      const double iou = PolygonIou(*group.truth[t], *group.detections[d]);
      if (iou >= min_iou) candidates.emplace_back(iou, t, d);
    }
  }
  std::sort(candidates.begin(), candidates.end(),
            [](const auto& a, const auto& b) { return std::get<0>(a) > std::get<0>(b); });
  std::vector<bool> truth_used(group.truth.size(), false);
  std::vector<bool> detection_used(group.detections.size(), false);
  for (const auto& [iou, t, d] : candidates) {
    if (truth_used[t] || detection_used[d]) continue;
    truth_used[t] = detection_used[d] = true;
    ++counts->true_positives;
    counts->iou_sum += iou;
  }
}

void Accumulate(const DetectionCounts& part, DetectionCounts* total) {
  total->detections += part.detections;
  total->true_polygons += part.true_polygons;
  total->true_positives += part.true_positives;
  total->iou_sum += part.iou_sum;
}

std::optional<double> Ratio(double numerator, int64_t denominator) {
  if (denominator == 0) return std::nullopt;
  return numerator / static_cast<double>(denominator);
}

}  // namespace

std::optional<double> DetectionCounts::Precision() const { return Ratio(true_positives, detections); }
std::optional<double> DetectionCounts::Recall() const { return Ratio(true_positives, true_polygons); }
std::optional<double> DetectionCounts::Overlap() const { return Ratio(iou_sum, true_positives); }

absl::Status Roi2dOptions::Validate() const {
  if (!(min_iou > 0.0 && min_iou <= 1.0)) {
    return absl::InvalidArgumentError(absl::StrCat("min_iou must be in (0, 1], got ", min_iou));
  }
  return absl::OkStatus();
}

absl::StatusOr<Roi2dMetrics> ComputeRoi2dMetrics(const std::vector<RoiPolygon>& truth,
                                                 const std::vector<RoiPolygon>& detections,
                                                 const Roi2dOptions& options) {
  A3D_RETURN_IF_ERROR(options.Validate());
  std::map<FrameRoi, FrameRoiPolygons> groups;
  for (const RoiPolygon& polygon : truth) {
    groups[{polygon.frame_index, polygon.roi_id}].truth.push_back(&polygon.polygon_px);
  }
  for (const RoiPolygon& polygon : detections) {
    groups[{polygon.frame_index, polygon.roi_id}].detections.push_back(&polygon.polygon_px);
  }
  Roi2dMetrics metrics;
  for (const auto& [key, group] : groups) {
    DetectionCounts counts;
    counts.true_polygons = static_cast<int64_t>(group.truth.size());
    counts.detections = static_cast<int64_t>(group.detections.size());
    MatchPolygons(group, options.min_iou, &counts);
    Accumulate(counts, &metrics.per_roi[key.second]);
    Accumulate(counts, &metrics.all);
  }
  return metrics;
}

}  // namespace a3d

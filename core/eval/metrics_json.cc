#include "core/eval/metrics_json.h"

#include <optional>
#include <string>

#include "core/eval/statistics.h"

namespace a3d {
namespace {

using Json = nlohmann::json;

Json OrNull(const std::optional<double>& value) { return value ? Json(*value) : Json(nullptr); }

std::optional<double> Share(int64_t part, int64_t whole) {
  if (whole == 0) return std::nullopt;
  return static_cast<double>(part) / static_cast<double>(whole);
}

// `summary` under keys <name>_mean, _median, _rms, _max (null when empty).
void AddSummary(const std::string& name, const SampleSummary& summary, Json* json) {
  const bool empty = summary.count == 0;
  using Entry = std::pair<const char*, double>;
  for (const auto& [suffix, value] : {Entry{"_mean", summary.mean}, Entry{"_median", summary.median},
                                      Entry{"_rms", summary.rms}, Entry{"_max", summary.max}}) {
    (*json)[name + suffix] = empty ? Json(nullptr) : Json(value);
  }
}

Json DetectionCountsJson(const DetectionCounts& counts) {
  return {{"precision", OrNull(counts.Precision())},
          {"recall", OrNull(counts.Recall())},
          {"overlap", OrNull(counts.Overlap())},
          {"detections", counts.detections},
          {"true_polygons", counts.true_polygons},
          {"true_positives", counts.true_positives}};
}

}  // namespace

Json ToJson(const SimilarityTransform& transform) {
  const Rigid3d& rigid = transform.target_from_source;
  return {{"scale", transform.scale},
          {"rotation_deg", RotationDistanceDeg(Rigid3d(), rigid)},
          {"quaternion_xyzw", {rigid.rotation.x(), rigid.rotation.y(), rigid.rotation.z(),
                               rigid.rotation.w()}},
          {"translation_m", {rigid.translation.x(), rigid.translation.y(), rigid.translation.z()}}};
}

Json ToJson(const TrajectoryErrors& errors) {
  return {{"ate_rmse_m", errors.ate_rmse_m},
          {"ate_mean_m", errors.ate_mean_m},
          {"ate_median_m", errors.ate_median_m},
          {"ate_max_m", errors.ate_max_m},
          {"rpe_trans_m_per_m", OrNull(errors.rpe_trans_m_per_m)},
          {"rpe_rot_deg_per_m", OrNull(errors.rpe_rot_deg_per_m)},
          {"rpe_pairs", errors.rpe_pairs},
          {"estimated_poses", errors.estimated_poses},
          {"true_poses", errors.true_poses},
          {"associated_poses", errors.associated_poses},
          {"truth_from_estimate", ToJson(errors.truth_from_estimate)}};
}

Json ToJson(const MeshMetrics& metrics) {
  Json json = {
          {"accuracy_m", metrics.accuracy_m.count == 0 ? Json(nullptr) : Json(metrics.accuracy_m.mean)},
          {"completeness", metrics.completeness},
          {"completeness_samples", metrics.completeness_samples},
          {"completeness_roi_faces", metrics.completeness_roi_faces ? Json(*metrics.completeness_roi_faces) : Json(nullptr)},
          {"completeness_roi_samples", metrics.roi_samples},
          {"reference_surface", metrics.reference_surface},
          {"reference_area_m2", metrics.reference_area_m2},
          {"reconstructed_vertices", metrics.reconstructed_vertices},
          {"reconstructed_faces", metrics.reconstructed_faces}};
  AddSummary("accuracy_m", metrics.accuracy_m, &json);
  return json;
}

Json ToJson(const LocalizationMetrics& metrics) {
  Json json = {{"rate", metrics.Rate()},
               {"localized_frames", metrics.localized_frames},
               {"true_frames", metrics.true_frames},
               {"result_poses", metrics.result_poses}};
  AddSummary("position_error_m", Summarize(metrics.position_error_m), &json);
  AddSummary("rotation_error_deg", Summarize(metrics.rotation_error_deg), &json);
  return json;
}

Json ToJson(const GazeErrors& errors) {
  Json json = {{"compared_samples", static_cast<int64_t>(errors.angular_error_deg.size())},
               {"true_hits", errors.true_hits},
               {"mapped_rate", OrNull(Share(errors.angular_error_deg.size(), errors.true_hits))},
               {"roi_agreement", OrNull(Share(errors.roi_agreeing, errors.roi_compared))},
               {"true_samples", errors.true_samples},
               {"result_samples", errors.result_samples},
               {"result_unmatched", errors.result_unmatched}};
  AddSummary("angular_error_deg", Summarize(errors.angular_error_deg), &json);
  AddSummary("euclidean_error_m", Summarize(errors.euclidean_error_m), &json);
  return json;
}

Json ToJson(const FixationScores& scores) {
  const SampleSummary onset = Summarize(scores.onset_error_ms);
  const bool none = onset.count == 0;
  return {{"true_fixations", scores.true_fixations},
          {"detected_fixations", scores.detected_fixations},
          {"found", scores.found},
          {"found_share", OrNull(Share(scores.found, scores.true_fixations))},
          {"onset_error_ms_mean", none ? Json(nullptr) : Json(onset.mean)},
          {"onset_error_ms_median", none ? Json(nullptr) : Json(onset.median)}};
}

Json ToJson(const Roi2dMetrics& metrics) {
  Json json = DetectionCountsJson(metrics.all);
  Json per_roi = Json::object();
  for (const auto& [roi, counts] : metrics.per_roi) per_roi[std::to_string(roi)] = DetectionCountsJson(counts);
  json["per_roi"] = std::move(per_roi);
  return json;
}

Json ToJson(const Roi3dOverlap& overlap) {
  Json per_roi = Json::object();
  for (const auto& [roi, entry] : overlap.per_roi) {
    per_roi[std::to_string(roi)] = {{"overlap", OrNull(entry.Iou())},
                                    {"result_area_m2", entry.result_area_m2},
                                    {"true_area_m2", entry.true_area_m2},
                                    {"intersection_area_m2", entry.intersection_area_m2}};
  }
  return {{"mean", OrNull(overlap.mean_iou)}, {"per_roi", std::move(per_roi)}};
}

Json ToJson(const AoiComparison& comparison) {
  const int64_t entries = comparison.entries;
  return {{"participants_compared", comparison.participants_compared},
          {"participants_missing", comparison.participants_missing},
          {"participants_extra", comparison.participants_extra},
          {"entries", entries},
          {"hit_samples_mad", OrNull(comparison.hit_samples.Mean())},
          {"fixation_count_mad", OrNull(comparison.fixation_count.Mean())},
          {"dwell_count_mad", OrNull(comparison.dwell_count.Mean())},
          {"total_dwell_ms_mad", OrNull(comparison.total_dwell_ms.Mean())},
          {"mean_dwell_ms_mad", OrNull(comparison.mean_dwell_ms.Mean())},
          {"first_fixation_ms_mad", OrNull(comparison.first_fixation_ms.Mean())},
          {"fixation_count_agreement", OrNull(Share(comparison.fixation_count_equal, entries))},
          {"dwell_count_agreement", OrNull(Share(comparison.dwell_count_equal, entries))},
          {"first_fixation_presence_agreement",
           OrNull(Share(comparison.first_fixation_presence_equal, entries))}};
}

}  // namespace a3d

#include "core/eval/gaze_metrics.h"

#include <cmath>
#include <unordered_map>

#include "core/eval/statistics.h"

namespace a3d {

double AngleSeenFromDeg(const Eigen::Vector3d& p_eye, const Eigen::Vector3d& p_a,
                        const Eigen::Vector3d& p_b) {
  const Eigen::Vector3d a = p_a - p_eye;
  const Eigen::Vector3d b = p_b - p_eye;
  if (a.squaredNorm() == 0.0 || b.squaredNorm() == 0.0) return 0.0;
  // atan2 of |a x b| and a . b is accurate for small angles, unlike acos.
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / M_PI;
}

GazeErrors ComputeGazeErrors(const std::vector<GazeTruthSample>& truth,
                             const std::vector<GazeHit>& results,
                             const SimilarityTransform& truth_from_results) {
  GazeErrors errors;
  errors.true_samples = static_cast<int64_t>(truth.size());
  errors.result_samples = static_cast<int64_t>(results.size());
  std::unordered_map<int64_t, const GazeTruthSample*> truth_at;
  for (const GazeTruthSample& sample : truth) {
    truth_at.emplace(sample.timestamp_ns, &sample);
    if (sample.event != GazeEventType::kBlink && sample.p_hit_world) ++errors.true_hits;
  }
  for (const GazeHit& hit : results) {
    const auto it = truth_at.find(hit.timestamp_ns);
    if (it == truth_at.end()) {
      ++errors.result_unmatched;
      continue;
    }
    const GazeTruthSample& sample = *it->second;
    if (sample.event == GazeEventType::kBlink) continue;
    ++errors.roi_compared;
    if (hit.roi_id == sample.roi_id || (hit.roi_id < 0 && sample.roi_id < 0)) ++errors.roi_agreeing;
    if (!sample.p_hit_world || !hit.p_hit_world) continue;
    const Eigen::Vector3d p_mapped = truth_from_results * *hit.p_hit_world;
    errors.angular_error_deg.push_back(
        AngleSeenFromDeg(sample.p_eye_world, p_mapped, *sample.p_hit_world));
    errors.euclidean_error_m.push_back((p_mapped - *sample.p_hit_world).norm());
  }
  return errors;
}

void GazeErrors::Add(const GazeErrors& other) {
  true_samples += other.true_samples;
  true_hits += other.true_hits;
  result_samples += other.result_samples;
  result_unmatched += other.result_unmatched;
  roi_compared += other.roi_compared;
  roi_agreeing += other.roi_agreeing;
  AppendValues(other.angular_error_deg, &angular_error_deg);
  AppendValues(other.euclidean_error_m, &euclidean_error_m);
}

}  // namespace a3d

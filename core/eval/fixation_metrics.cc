#include "core/eval/fixation_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace a3d {

std::vector<FixationInterval> TrueFixations(const std::vector<GazeTruthSample>& truth) {
  std::vector<FixationInterval> fixations;
  for (size_t i = 0; i < truth.size();) {
    if (truth[i].event != GazeEventType::kFixation) {
      ++i;
      continue;
    }
    size_t last = i;
    while (last + 1 < truth.size() && truth[last + 1].event == GazeEventType::kFixation) ++last;
    fixations.push_back({truth[i].timestamp_ns, truth[last].timestamp_ns});
    i = last + 1;
  }
  return fixations;
}

void FixationScores::Add(const FixationScores& other) {
  true_fixations += other.true_fixations;
  detected_fixations += other.detected_fixations;
  found += other.found;
  onset_error_ms.insert(onset_error_ms.end(), other.onset_error_ms.begin(), other.onset_error_ms.end());
}

FixationScores ScoreFixations(const std::vector<FixationInterval>& truth, const std::vector<FixationInterval>& detected,
                              const FixationMatchOptions& options) {
  FixationScores scores;
  scores.true_fixations = static_cast<int64_t>(truth.size());
  scores.detected_fixations = static_cast<int64_t>(detected.size());
  for (const FixationInterval& fixation : truth) {
    // Negative when the two do not meet, so a non-overlapping detection never counts, not
    // even for a zero-length true fixation.
    int64_t best_overlap_ns = std::numeric_limits<int64_t>::min();
    const FixationInterval* best = nullptr;
    for (const FixationInterval& candidate : detected) {
      const int64_t overlap_ns =
          std::min(fixation.end_ns, candidate.end_ns) - std::max(fixation.start_ns, candidate.start_ns);
      if (overlap_ns > best_overlap_ns) {
        best_overlap_ns = overlap_ns;
        best = &candidate;
      }
    }
    const double needed_ns = options.min_overlap_share * static_cast<double>(fixation.end_ns - fixation.start_ns);
    if (best == nullptr || best_overlap_ns < 0 || static_cast<double>(best_overlap_ns) < needed_ns) continue;
    ++scores.found;
    scores.onset_error_ms.push_back(1e-6 * std::abs(static_cast<double>(best->start_ns - fixation.start_ns)));
  }
  return scores;
}

}  // namespace a3d

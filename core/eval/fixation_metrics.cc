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

namespace {

// Time two intervals share; negative when they do not meet.
int64_t OverlapNs(const FixationInterval& a, const FixationInterval& b) {
  return std::min(a.end_ns, b.end_ns) - std::max(a.start_ns, b.start_ns);
}

}  // namespace

FixationScores ScoreFixations(const std::vector<FixationInterval>& truth, const std::vector<FixationInterval>& detected,
                              const FixationMatchOptions& options) {
  FixationScores scores;
  scores.true_fixations = static_cast<int64_t>(truth.size());
  scores.detected_fixations = static_cast<int64_t>(detected.size());
  // One to one: each detection is credited to the true fixation it overlaps most, so a
  // detection that merges two true fixations finds at most one of them.
  std::vector<const FixationInterval*> best_detection(truth.size(), nullptr);
  std::vector<int64_t> best_overlap_ns(truth.size(), std::numeric_limits<int64_t>::min());
  for (const FixationInterval& candidate : detected) {
    int64_t overlap_ns = std::numeric_limits<int64_t>::min();
    size_t owner = truth.size();
    for (size_t t = 0; t < truth.size(); ++t) {
      const int64_t o = OverlapNs(truth[t], candidate);
      if (o > overlap_ns) overlap_ns = o, owner = t;
    }
    if (owner == truth.size() || overlap_ns < 0) continue;
    if (overlap_ns > best_overlap_ns[owner]) best_overlap_ns[owner] = overlap_ns, best_detection[owner] = &candidate;
  }
  for (size_t t = 0; t < truth.size(); ++t) {
    const double needed_ns = options.min_overlap_share * static_cast<double>(truth[t].end_ns - truth[t].start_ns);
    if (best_detection[t] == nullptr || static_cast<double>(best_overlap_ns[t]) < needed_ns) continue;
    ++scores.found;
    scores.onset_error_ms.push_back(1e-6 * std::abs(static_cast<double>(best_detection[t]->start_ns - truth[t].start_ns)));
  }
  return scores;
}

}  // namespace a3d

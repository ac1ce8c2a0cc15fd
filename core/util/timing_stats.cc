#include "core/util/timing_stats.h"

#include <algorithm>

namespace a3d {

TimingStats ComputeTimingStats(const std::vector<int64_t>& timestamps_ns) {
  TimingStats stats;
  stats.count = static_cast<int64_t>(timestamps_ns.size());
  if (timestamps_ns.empty()) return stats;
  stats.first_ns = timestamps_ns.front();
  stats.last_ns = timestamps_ns.back();
  stats.duration_s = static_cast<double>(stats.last_ns - stats.first_ns) * 1e-9;
  if (timestamps_ns.size() < 2) return stats;
  std::vector<int64_t> intervals;
  intervals.reserve(timestamps_ns.size() - 1);
  for (size_t i = 1; i < timestamps_ns.size(); ++i) {
    const int64_t interval = timestamps_ns[i] - timestamps_ns[i - 1];
    if (interval <= 0) ++stats.non_increasing;
    intervals.push_back(interval);
  }
  std::vector<int64_t> sorted = intervals;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const int64_t median = sorted[sorted.size() / 2];
  stats.median_interval_s = static_cast<double>(median) * 1e-9;
  stats.rate_hz = median > 0 ? 1.0 / stats.median_interval_s : 0.0;
  int64_t longest = 0;
  for (int64_t interval : intervals) {
    longest = std::max(longest, interval);
    if (median > 0 && static_cast<double>(interval) > kGapFactor * static_cast<double>(median)) {
      ++stats.gaps;
    }
  }
  stats.longest_gap_s = static_cast<double>(longest) * 1e-9;
  return stats;
}

}  // namespace a3d

#pragma once
// Sampling statistics of a timestamp series: what `a3d inspect` reports for every stream.

#include <cstdint>
#include <vector>

namespace a3d {

struct TimingStats {
  int64_t count = 0;
  int64_t first_ns = 0;
  int64_t last_ns = 0;
  double duration_s = 0;        // last - first
  double rate_hz = 0;           // 1 / median interval (robust to drops); 0 if < 2 samples
  double median_interval_s = 0;
  int64_t gaps = 0;             // intervals longer than kGapFactor x the median interval
  double longest_gap_s = 0;     // longest interval overall
  int64_t non_increasing = 0;   // intervals <= 0 (duplicates or going back in time)
};

// An interval this many times the median counts as a gap (a dropped stretch of samples).
inline constexpr double kGapFactor = 2.5;

TimingStats ComputeTimingStats(const std::vector<int64_t>& timestamps_ns);

}  // namespace a3d

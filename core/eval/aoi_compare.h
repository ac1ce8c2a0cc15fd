#pragma once
// Computed vs true AOI statistics (docs/evaluation.md, "AOI statistics"). Participants
// present in both are compared; within one, every ROI of either side counts, a ROI absent
// on one side having all-zero statistics and no first fixation.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/eval/aoi_stats.h"

namespace a3d {

// Mean of |computed - true| over the entries where both have a value.
struct MeanAbsoluteDifference {
  double sum = 0.0;
  int64_t count = 0;
  void Add(double computed, double truth);
  std::optional<double> Mean() const;  // nullopt without entries
};

struct AoiComparison {
  std::vector<std::string> participants_compared;
  std::vector<std::string> participants_missing;  // in the truth, not in the results
  std::vector<std::string> participants_extra;    // in the results only
  int64_t entries = 0;                            // (participant, ROI) pairs compared
  MeanAbsoluteDifference hit_samples;
  MeanAbsoluteDifference fixation_count;
  MeanAbsoluteDifference dwell_count;
  MeanAbsoluteDifference total_dwell_ms;
  MeanAbsoluteDifference mean_dwell_ms;      // entries where both have dwells
  MeanAbsoluteDifference first_fixation_ms;  // entries where both have a first fixation
  // Entries whose counts are equal / whose first fixation exists on both sides or neither.
  int64_t fixation_count_equal = 0;
  int64_t dwell_count_equal = 0;
  int64_t first_fixation_presence_equal = 0;
};

AoiComparison CompareAoiStats(const AoiStats& computed, const AoiStats& truth);

}  // namespace a3d

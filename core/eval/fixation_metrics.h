#pragma once
// Detected fixations against the true eye-movement events (docs/evaluation.md,
// "Fixations"): a true fixation is a maximal run of consecutive gaze_truth.csv samples
// with event "fixation", from its first sample's time to its last's. Each detection is
// credited to the true fixation it overlaps most (one to one: a detection merging two true
// fixations finds one); a true fixation is found when its best credited detection covers
// at least half its duration; the onset error is |detected start - true start| of it.

#include <cstdint>
#include <vector>

#include "core/eval/result_tables.h"

namespace a3d {

// The true fixations of one recording's samples (in time order), in time order.
std::vector<FixationInterval> TrueFixations(const std::vector<GazeTruthSample>& truth);

struct FixationMatchOptions {
  double min_overlap_share = 0.5;  // of the true fixation's duration
};

struct FixationScores {
  int64_t true_fixations = 0;
  int64_t detected_fixations = 0;
  int64_t found = 0;
  std::vector<double> onset_error_ms;  // one per found true fixation

  // Pools another participant's scores into these.
  void Add(const FixationScores& other);
};

// A zero-length true fixation (one sample) is found by a detection that contains its time.
FixationScores ScoreFixations(const std::vector<FixationInterval>& truth, const std::vector<FixationInterval>& detected,
                              const FixationMatchOptions& options = {});

}  // namespace a3d

#pragma once
// Summary statistics of a list of errors.

#include <cstdint>
#include <vector>

namespace a3d {

struct SampleSummary {
  int64_t count = 0;
  double mean = 0.0;
  double median = 0.0;  // mean of the two middle values for an even count
  double rms = 0.0;
  double max = 0.0;
};

// All zero for an empty list.
SampleSummary Summarize(std::vector<double> values);

// Appends `values` to `*to` (pooling per-participant errors).
void AppendValues(const std::vector<double>& values, std::vector<double>* to);

}  // namespace a3d

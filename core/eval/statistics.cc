#include "core/eval/statistics.h"

#include <algorithm>
#include <cmath>

namespace a3d {

SampleSummary Summarize(std::vector<double> values) {
  SampleSummary summary;
  if (values.empty()) return summary;
  summary.count = static_cast<int64_t>(values.size());
  summary.max = values.front();
  double sum = 0.0;
  double sum_squares = 0.0;
  for (double value : values) {
    sum += value;
    sum_squares += value * value;
    summary.max = std::max(summary.max, value);
  }
  summary.mean = sum / values.size();
  summary.rms = std::sqrt(sum_squares / values.size());
  std::sort(values.begin(), values.end());
  const size_t middle = values.size() / 2;
  summary.median = values.size() % 2 == 1 ? values[middle]
                                          : 0.5 * (values[middle - 1] + values[middle]);
  return summary;
}

void AppendValues(const std::vector<double>& values, std::vector<double>* to) {
  to->insert(to->end(), values.begin(), values.end());
}

}  // namespace a3d

#pragma once
// Statistics the timing harnesses in bench/ share (they report medians: the machine is
// shared and noisy).

#include <algorithm>
#include <vector>

namespace a3d::bench {

// The median of `values` (the mean of the two middle ones for an even count); 0 when empty.
inline double Median(std::vector<double> values) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  const size_t n = values.size();
  return n % 2 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

}  // namespace a3d::bench

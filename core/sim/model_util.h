#pragma once
// Small helpers shared by the simulator's stochastic models (eye, EDA): option range checks
// for Validate(), seeded random streams, sample timestamps.

#include <cmath>
#include <cstdint>
#include <random>
#include <string_view>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "core/util/status.h"

namespace a3d::sim {

// The range checks return InvalidArgument naming the struct field and its value, or OK.

// OK when lo <= value <= hi (NaN fails); `field` is e.g. "EyeModelOptions.noise_deg".
inline absl::Status CheckInRange(std::string_view field, double value, double lo, double hi) {
  if (value >= lo && value <= hi) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat(ToAbsl(field), " is ", value, ", must be in [", lo, ", ", hi, "]"));
}

// OK when 0 < value and value is finite.
inline absl::Status CheckPositive(std::string_view field, double value) {
  if (value > 0 && std::isfinite(value)) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat(ToAbsl(field), " is ", value, ", must be positive and finite"));
}

// OK when 0 <= value and value is finite.
inline absl::Status CheckNonNegative(std::string_view field, double value) {
  if (value >= 0 && std::isfinite(value)) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat(ToAbsl(field), " is ", value, ", must be non-negative and finite"));
}

// A generator for one independent random stream of a model: streams of the same seed do not
// shift each other when one of them draws more or fewer numbers.
inline std::mt19937 MakeRandomStream(uint32_t seed, uint32_t stream) {
  std::seed_seq seq{seed, stream};
  return std::mt19937(seq);
}

// Timestamp of sample k of a stream at rate_hz starting at start_ns, rounded to the
// nanosecond without accumulating error.
inline int64_t SampleTimestampNs(int64_t start_ns, int64_t k, double rate_hz) {
  return start_ns + std::llround(static_cast<double>(k) * 1e9 / rate_hz);
}

}  // namespace a3d::sim

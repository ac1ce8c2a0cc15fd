#include "core/sim/eda_model.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace a3d::sim {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

constexpr int64_t kS = 1'000'000'000;

// Only stimulus-driven SCRs, no drift, no noise: the phasic response alone.
EdaOptions CleanOptions() {
  EdaOptions options;
  options.tonic_drift_us = 0;
  options.noise_us = 0;
  options.scr_rate_per_min = 0;
  options.stimulus_response_probability = 1;
  return options;
}

double StdDev(const std::vector<double>& values) {
  const double mean = std::accumulate(values.begin(), values.end(), 0.0) / values.size();
  double sum_sq = 0;
  for (const double v : values) sum_sq += (v - mean) * (v - mean);
  return std::sqrt(sum_sq / (values.size() - 1));
}

TEST(EdaOptionsTest, DefaultsAreValid) { EXPECT_TRUE(EdaOptions().Validate().ok()); }

TEST(EdaOptionsTest, RejectsZeroAndNegativeRatesAndLevels) {
  const auto expect_invalid = [](const EdaOptions& options, const std::string& field) {
    const absl::Status status = options.Validate();
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << field;
    EXPECT_THAT(std::string(status.message()), HasSubstr(field));
  };
  EdaOptions options;
  options.rate_hz = 0;
  expect_invalid(options, "rate_hz");
  options = {};
  options.rate_hz = -4;
  expect_invalid(options, "rate_hz");
  options = {};
  options.tonic_us = 0;
  expect_invalid(options, "tonic_us");
  options = {};
  options.scr_rate_per_min = -1;
  expect_invalid(options, "scr_rate_per_min");
  options = {};
  options.scr_amplitude_us = 0;
  expect_invalid(options, "scr_amplitude_us");
  options = {};
  options.stimulus_response_probability = 1.2;
  expect_invalid(options, "stimulus_response_probability");
  options = {};
  options.noise_us = -0.01;
  expect_invalid(options, "noise_us");
}

TEST(SimulateEdaTest, StreamIsNamedAndSampledExactlyAtTheRate) {
  const int64_t start_ns = 5 * kS + 3;
  const ExtraStream stream = SimulateEda(EdaOptions(), start_ns, start_ns + 60 * kS, {});
  EXPECT_EQ(stream.name, "eda");
  EXPECT_THAT(stream.columns, ElementsAre("eda_uS"));
  ASSERT_EQ(stream.timestamps_ns.size(), 241u);
  ASSERT_EQ(stream.values.size(), stream.timestamps_ns.size());
  for (size_t k = 0; k < stream.timestamps_ns.size(); ++k) {
    EXPECT_EQ(stream.timestamps_ns[k], start_ns + static_cast<int64_t>(k) * kS / 4);
    EXPECT_GT(stream.values[k], 0);
  }
}

TEST(SimulateEdaTest, WithoutResponsesTheLevelDriftsSlowlyAroundTheTonicLevel) {
  EdaOptions options;
  options.scr_rate_per_min = 0;
  const ExtraStream stream = SimulateEda(options, 0, 1200 * kS, {});
  const double mean =
      std::accumulate(stream.values.begin(), stream.values.end(), 0.0) / stream.values.size();
  EXPECT_NEAR(mean, options.tonic_us, options.tonic_drift_us);  // ~4 standard errors
  const double spread = StdDev(stream.values);
  EXPECT_GT(spread, 0.4 * options.tonic_drift_us);
  EXPECT_LT(spread, 1.6 * options.tonic_drift_us);
  std::vector<double> steps;
  for (size_t k = 1; k < stream.values.size(); ++k) {
    steps.push_back(stream.values[k] - stream.values[k - 1]);
  }
  // Per 0.25 s: drift ~0.018 uS and noise ~0.014 uS, far below the drift's range.
  EXPECT_LT(StdDev(steps), 0.04);
}

TEST(SimulateEdaTest, StimulusEvokesABatemanShapedResponse) {
  EdaOptions options = CleanOptions();
  options.rate_hz = 100;
  const int64_t stimulus_ns = 10 * kS;
  const std::vector<SkinConductanceResponse> scrs =
      PlanSkinConductanceResponses(options, 0, 40 * kS, {stimulus_ns});
  ASSERT_EQ(scrs.size(), 1u);
  EXPECT_GE(scrs[0].onset_ns, stimulus_ns + 1 * kS);  // latency 1-3 s
  EXPECT_LE(scrs[0].onset_ns, stimulus_ns + 3 * kS);
  EXPECT_GT(scrs[0].amplitude_us, 0.05);
  EXPECT_LT(scrs[0].amplitude_us, 2.0);

  const ExtraStream stream = SimulateEda(options, 0, 40 * kS, {stimulus_ns});
  size_t peak = 0;
  for (size_t k = 0; k < stream.values.size(); ++k) {
    if (stream.timestamps_ns[k] <= scrs[0].onset_ns) {
      ASSERT_DOUBLE_EQ(stream.values[k], options.tonic_us) << k;
    }
    if (stream.values[k] > stream.values[peak]) peak = k;
  }
  const double peak_after_onset_s =
      static_cast<double>(stream.timestamps_ns[peak] - scrs[0].onset_ns) / kS;
  EXPECT_NEAR(peak_after_onset_s, ScrPeakTimeS(), 0.01);
  EXPECT_NEAR(stream.values[peak], options.tonic_us + scrs[0].amplitude_us, 1e-4);
  EXPECT_NEAR(stream.values.back(), options.tonic_us, 1e-3);  // recovered 27+ s later
}

TEST(ScrShapeTest, RiseAndRecoveryTimesAreInTheLiteratureRanges) {
  EXPECT_EQ(ScrShape(-1), 0);
  EXPECT_EQ(ScrShape(0), 0);
  const double peak_s = ScrPeakTimeS();
  EXPECT_NEAR(ScrShape(peak_s), 1, 1e-12);
  EXPECT_LT(ScrShape(peak_s - 0.01), 1);
  EXPECT_LT(ScrShape(peak_s + 0.01), 1);
  // Rise time 1-3 s (Dawson et al. 2007); the brief's "~1 s".
  EXPECT_GE(peak_s, 1.0);
  EXPECT_LE(peak_s, 1.5);
  // Half recovery 2-10 s after the peak.
  double half_s = peak_s;
  while (ScrShape(half_s) > 0.5) half_s += 0.001;
  EXPECT_GE(half_s - peak_s, 2.0);
  EXPECT_LE(half_s - peak_s, 4.0);
}

TEST(PlanSkinConductanceResponsesTest, SpontaneousResponsesComeAtTheConfiguredRate) {
  EdaOptions options;
  const std::vector<SkinConductanceResponse> scrs =
      PlanSkinConductanceResponses(options, 0, 3600 * kS, {});
  const double expected = options.scr_rate_per_min * 60;
  EXPECT_NEAR(static_cast<double>(scrs.size()), expected, 0.2 * expected);  // ~3 std
  EXPECT_TRUE(std::all_of(scrs.begin(), scrs.end(),
                          [](const SkinConductanceResponse& scr) { return scr.spontaneous; }));
  EXPECT_TRUE(std::is_sorted(scrs.begin(), scrs.end(), [](const auto& a, const auto& b) {
    return a.onset_ns < b.onset_ns;
  }));
}

TEST(PlanSkinConductanceResponsesTest, StimuliRespondWithTheProbabilityOutsideTheRefractoryTime) {
  EdaOptions options = CleanOptions();
  options.stimulus_response_probability = 0.8;
  std::vector<int64_t> stimuli_ns;
  for (int i = 0; i < 400; ++i) stimuli_ns.push_back(i * 10 * kS);
  const size_t responses = PlanSkinConductanceResponses(options, 0, 4000 * kS, stimuli_ns).size();
  EXPECT_NEAR(static_cast<double>(responses), 320, 24);  // ~3 std of a binomial

  // Stimuli 1 s apart: at most one response per refractory time (3 s).
  options.stimulus_response_probability = 1;
  std::vector<int64_t> dense_ns;
  for (int i = 0; i < 30; ++i) dense_ns.push_back(i * kS);
  const std::vector<SkinConductanceResponse> dense =
      PlanSkinConductanceResponses(options, 0, 40 * kS, dense_ns);
  EXPECT_EQ(dense.size(), 10u);
}

TEST(SimulateEdaTest, DeterministicForASeed) {
  EdaOptions options;
  const std::vector<int64_t> stimuli_ns = {5 * kS, 20 * kS, 21 * kS, 50 * kS};
  const ExtraStream a = SimulateEda(options, 0, 120 * kS, stimuli_ns);
  EXPECT_EQ(a.values, SimulateEda(options, 0, 120 * kS, stimuli_ns).values);
  options.seed = 7;
  EXPECT_NE(a.values, SimulateEda(options, 0, 120 * kS, stimuli_ns).values);
}

}  // namespace
}  // namespace a3d::sim

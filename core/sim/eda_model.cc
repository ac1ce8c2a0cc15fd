#include "core/sim/eda_model.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "core/sim/model_util.h"
#include "core/util/logging.h"
#include "core/util/status.h"

namespace a3d::sim {
namespace {

constexpr double kNsPerS = 1e9;
// Bateman time constants (see the header for the sources).
constexpr double kTauRiseS = 0.75;
constexpr double kTauDecayS = 3.0;
// Latency from stimulus to SCR onset, uniform (Dawson et al. 2007: 1-3 s).
constexpr double kMinLatencyS = 1.0;
constexpr double kMaxLatencyS = 3.0;
// Stimuli closer than this to the previous elicited SCR add no new one.
constexpr double kStimulusRefractoryS = 3.0;
// Spread of ln(amplitude); spontaneous SCRs are this much smaller than elicited ones.
constexpr double kAmplitudeSigma = 0.5;
constexpr double kSpontaneousAmplitudeScale = 0.5;
// An SCR contributes nothing measurable this long after its onset (exp(-10) of the peak).
constexpr double kScrSupportS = 10 * kTauDecayS;
constexpr double kMinConductanceUs = 0.01;

enum class Stream : uint32_t { kStimulusScrs = 1, kSpontaneousScrs = 2, kSignal = 3 };

std::mt19937 MakeRng(uint32_t seed, Stream stream) {
  return MakeRandomStream(seed, static_cast<uint32_t>(stream));
}

double Bateman(double t_s) { return std::exp(-t_s / kTauDecayS) - std::exp(-t_s / kTauRiseS); }

int64_t SecondsToNs(double seconds) { return std::llround(seconds * kNsPerS); }

std::vector<SkinConductanceResponse> StimulusScrs(const EdaOptions& options,
                                                  std::vector<int64_t> stimulus_times_ns) {
  std::sort(stimulus_times_ns.begin(), stimulus_times_ns.end());
  std::mt19937 rng = MakeRng(options.seed, Stream::kStimulusScrs);
  std::bernoulli_distribution responds(options.stimulus_response_probability);
  std::uniform_real_distribution<double> latency_s(kMinLatencyS, kMaxLatencyS);
  std::lognormal_distribution<double> amplitude_us(std::log(options.scr_amplitude_us),
                                                   kAmplitudeSigma);
  std::vector<SkinConductanceResponse> scrs;
  int64_t last_elicited_ns = 0;
  for (const int64_t stimulus_ns : stimulus_times_ns) {
    const bool refractory = !scrs.empty() &&
                            stimulus_ns - last_elicited_ns < SecondsToNs(kStimulusRefractoryS);
    // Always draw, so one stimulus more or less does not reshuffle the others.
    const bool responded = responds(rng);
    const double latency = latency_s(rng);
    const double amplitude = amplitude_us(rng);
    if (refractory || !responded) continue;
    scrs.push_back({stimulus_ns + SecondsToNs(latency), amplitude, false});
    last_elicited_ns = stimulus_ns;
  }
  return scrs;
}

std::vector<SkinConductanceResponse> SpontaneousScrs(const EdaOptions& options,
                                                     int64_t start_ns, int64_t end_ns) {
  std::vector<SkinConductanceResponse> scrs;
  if (options.scr_rate_per_min <= 0) return scrs;
  std::mt19937 rng = MakeRng(options.seed, Stream::kSpontaneousScrs);
  std::exponential_distribution<double> gap_s(options.scr_rate_per_min / 60.0);
  std::lognormal_distribution<double> amplitude_us(
      std::log(kSpontaneousAmplitudeScale * options.scr_amplitude_us), kAmplitudeSigma);
  for (int64_t t_ns = start_ns + SecondsToNs(gap_s(rng)); t_ns <= end_ns;
       t_ns += SecondsToNs(gap_s(rng))) {
    scrs.push_back({t_ns, amplitude_us(rng), true});
  }
  return scrs;
}

// Sum of the SCRs active at t_ns; `first` is advanced past SCRs that have died out.
double PhasicUs(const std::vector<SkinConductanceResponse>& scrs, int64_t t_ns, size_t* first) {
  while (*first < scrs.size() && scrs[*first].onset_ns + SecondsToNs(kScrSupportS) < t_ns) {
    ++*first;
  }
  double sum_us = 0;
  for (size_t i = *first; i < scrs.size() && scrs[i].onset_ns <= t_ns; ++i) {
    sum_us += scrs[i].amplitude_us * ScrShape((t_ns - scrs[i].onset_ns) / kNsPerS);
  }
  return sum_us;
}

}  // namespace

absl::Status EdaOptions::Validate() const {
  A3D_RETURN_IF_ERROR(CheckInRange("EdaOptions.rate_hz", rate_hz, 1e-3, 1e4));
  A3D_RETURN_IF_ERROR(CheckPositive("EdaOptions.tonic_us", tonic_us));
  A3D_RETURN_IF_ERROR(CheckNonNegative("EdaOptions.tonic_drift_us", tonic_drift_us));
  A3D_RETURN_IF_ERROR(
      CheckPositive("EdaOptions.tonic_drift_time_constant_s", tonic_drift_time_constant_s));
  A3D_RETURN_IF_ERROR(CheckNonNegative("EdaOptions.scr_rate_per_min", scr_rate_per_min));
  A3D_RETURN_IF_ERROR(CheckPositive("EdaOptions.scr_amplitude_us", scr_amplitude_us));
  A3D_RETURN_IF_ERROR(CheckInRange("EdaOptions.stimulus_response_probability",
                                   stimulus_response_probability, 0, 1));
  return CheckNonNegative("EdaOptions.noise_us", noise_us);
}

double ScrShape(double seconds_after_onset) {
  if (seconds_after_onset <= 0) return 0;
  static const double peak = Bateman(ScrPeakTimeS());
  return Bateman(seconds_after_onset) / peak;
}

double ScrPeakTimeS() {
  // d/dt Bateman = 0  <=>  t = ln(tau_decay / tau_rise) * tau_rise * tau_decay / (tau_decay - tau_rise).
  return std::log(kTauDecayS / kTauRiseS) * kTauRiseS * kTauDecayS / (kTauDecayS - kTauRiseS);
}

std::vector<SkinConductanceResponse> PlanSkinConductanceResponses(
    const EdaOptions& options, int64_t start_ns, int64_t end_ns,
    const std::vector<int64_t>& stimulus_times_ns) {
  A3D_CHECK(options.Validate().ok());
  std::vector<SkinConductanceResponse> scrs = StimulusScrs(options, stimulus_times_ns);
  std::erase_if(scrs, [&](const SkinConductanceResponse& scr) { return scr.onset_ns > end_ns; });
  const std::vector<SkinConductanceResponse> spontaneous =
      SpontaneousScrs(options, start_ns, end_ns);
  scrs.insert(scrs.end(), spontaneous.begin(), spontaneous.end());
  std::stable_sort(scrs.begin(), scrs.end(),
                   [](const SkinConductanceResponse& a, const SkinConductanceResponse& b) {
                     return a.onset_ns < b.onset_ns;
                   });
  return scrs;
}

ExtraStream SimulateEda(const EdaOptions& options, int64_t start_ns, int64_t end_ns,
                        const std::vector<int64_t>& stimulus_times_ns) {
  const std::vector<SkinConductanceResponse> scrs =
      PlanSkinConductanceResponses(options, start_ns, end_ns, stimulus_times_ns);
  ExtraStream stream;
  stream.name = "eda";
  stream.columns = {"eda_uS"};
  std::mt19937 rng = MakeRng(options.seed, Stream::kSignal);
  std::normal_distribution<double> unit_normal(0.0, 1.0);
  // Ornstein-Uhlenbeck drift, updated exactly for the sample step.
  const double decay =
      std::exp(-1.0 / (options.rate_hz * options.tonic_drift_time_constant_s));
  const double innovation_us = options.tonic_drift_us * std::sqrt(1.0 - decay * decay);
  double drift_us = options.tonic_drift_us * unit_normal(rng);
  size_t first_active = 0;
  for (int64_t k = 0;; ++k) {
    const int64_t t_ns = SampleTimestampNs(start_ns, k, options.rate_hz);
    if (t_ns > end_ns) break;
    if (k > 0) drift_us = decay * drift_us + innovation_us * unit_normal(rng);
    const double value_us = options.tonic_us + drift_us + PhasicUs(scrs, t_ns, &first_active) +
                            options.noise_us * unit_normal(rng);
    stream.timestamps_ns.push_back(t_ns);
    stream.values.push_back(std::max(value_us, kMinConductanceUs));
  }
  return stream;
}

}  // namespace a3d::sim

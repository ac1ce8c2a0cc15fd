#pragma once
// Electrodermal activity (skin conductance) of the synthetic ETG recording: a slowly
// drifting tonic level (SCL) plus phasic skin-conductance responses (SCRs) after stimuli
// (e.g. fixations on targets) and spontaneous, non-specific ones, plus sensor noise.
// Deterministic for a seed (with a given standard library).
//
// Literature values used (defaults below):
//  - SCR shape: Bateman function exp(-t/tau_decay) - exp(-t/tau_rise), the impulse response
//    of Benedek & Kaernbach 2010 (J Neurosci Methods 190:80), with tau_rise 0.75 s and
//    tau_decay 3 s: peak 1.39 s after onset, half recovery 2.9 s after the peak. Dawson,
//    Schell & Filion 2007 (Handbook of Psychophysiology, ch. 7): latency 1-3 s, rise time
//    1-3 s, half recovery 2-10 s, amplitude 0.1-1.0 uS.
//  - Non-specific SCRs: 1-3 per minute at rest (Dawson et al. 2007).
//  - SCL: 2-20 uS typical (Dawson et al. 2007); wrist sensors read low, hence 2 uS.

#include <cstdint>
#include <vector>

#include "absl/status/status.h"
#include "core/capture/recording.h"

namespace a3d::sim {

struct EdaOptions {
  double rate_hz = 4;                        // sample rate (Empatica E4: 4 Hz)
  double tonic_us = 2.0;                     // mean skin-conductance level
  double tonic_drift_us = 0.2;               // std of the slow drift around tonic_us
  double tonic_drift_time_constant_s = 60;   // correlation time of the drift
  double scr_rate_per_min = 3;               // spontaneous (non-specific) SCRs
  double scr_amplitude_us = 0.3;             // median SCR amplitude after a stimulus
  double stimulus_response_probability = 0.8;  // share of stimuli that elicit an SCR
  double noise_us = 0.01;                    // per-sample Gaussian sensor noise
  uint32_t seed = 1;

  absl::Status Validate() const;
};

// One phasic response: onset time (after the latency) and peak amplitude.
struct SkinConductanceResponse {
  int64_t onset_ns = 0;
  double amplitude_us = 0;
  bool spontaneous = false;
};

// The Bateman-shaped SCR, normalised to a peak of 1; 0 before onset.
double ScrShape(double seconds_after_onset);
// Seconds from onset to the peak of ScrShape.
double ScrPeakTimeS();

// The SCRs over [start_ns, end_ns]: one after each stimulus with probability
// stimulus_response_probability (latency uniform in 1-3 s; a stimulus within 3 s of the
// previous elicited one adds none, closely spaced stimuli merge into one response), and
// spontaneous ones at scr_rate_per_min (Poisson, half the stimulus amplitude).
// Ordered by onset. Options must be valid (checked).
std::vector<SkinConductanceResponse> PlanSkinConductanceResponses(
    const EdaOptions& options, int64_t start_ns, int64_t end_ns,
    const std::vector<int64_t>& stimulus_times_ns);

// Stream "eda" with the single column "eda_uS", sampled at rate_hz from start_ns through
// end_ns (sample k at start_ns + round(k * 1e9 / rate_hz)); never below 0.01 uS.
// Options must be valid (checked: call Validate() on user input first).
ExtraStream SimulateEda(const EdaOptions& options, int64_t start_ns, int64_t end_ns,
                        const std::vector<int64_t>& stimulus_times_ns);

}  // namespace a3d::sim

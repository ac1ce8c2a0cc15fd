#pragma once
// Attention statistics per ROI (area of interest) from per-sample ROI hits: hit samples,
// fixations, dwells (visits), dwell times, time to first fixation. The definitions are in
// docs/evaluation.md ("AOI statistics"); the simulator uses this to write the true
// aoi_stats.json and the evaluator to compare a pipeline's statistics against it, so this
// file depends only on core/util, the standard library and nlohmann::json (target
// a3d_eval_aoi).

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace a3d {

enum class GazeEventType { kUnknown, kFixation, kSaccade, kPursuit, kBlink };

// "fixation", "saccade", "pursuit", "blink"; anything else is nullopt.
std::optional<GazeEventType> ParseGazeEventType(std::string_view name);
std::string_view GazeEventTypeName(GazeEventType type);  // "unknown" for kUnknown

// One gaze sample: when it was taken, which ROI the gaze ray hit (-1: none) and the eye
// movement it belongs to.
struct AoiSample {
  int64_t timestamp_ns = 0;
  int roi_id = -1;
  GazeEventType event = GazeEventType::kUnknown;
};

struct AoiStatsOptions {
  // Dwells shorter than this are dropped (the paper's rule for its dwell-time histogram).
  double min_dwell_ms = 35.0;
  // Runs of at most this many samples off the ROI inside a visit do not end it
  // ("gaps shorter than 2 samples are ignored").
  int max_bridged_gap_samples = 1;
  absl::Status Validate() const;
};

struct RoiAoiStats {
  int64_t hit_samples = 0;       // samples whose ray hit the ROI (blink samples never do)
  int64_t fixation_count = 0;    // fixations attributed to the ROI
  int64_t dwell_count = 0;       // visits of at least min_dwell_ms
  double total_dwell_ms = 0.0;   // sum of dwell_times_ms
  std::vector<double> dwell_times_ms;  // in order of entry
  // From the recording's first gaze sample to the start of the first fixation on the ROI.
  std::optional<double> first_fixation_ms;
};

// Per ROI id; only ROIs hit at least once appear.
using ParticipantAoiStats = std::map<int, RoiAoiStats>;

struct AoiStats {
  std::map<std::string, ParticipantAoiStats> participants;
};

// Statistics of one participant's recording. `samples` must be in time order
// (non-decreasing timestamps), else InvalidArgument naming the sample index.
absl::StatusOr<ParticipantAoiStats> ComputeAoiStats(const std::vector<AoiSample>& samples,
                                                    const AoiStatsOptions& options = {});

// The aoi_stats.json schema of docs/evaluation.md:
//   {"participants": {"<participant>": {"rois": {"<roi_id>": {"hit_samples": n,
//     "fixation_count": n, "dwell_count": n, "total_dwell_ms": x, "dwell_times_ms": [..],
//     "first_fixation_ms": x | null}}}}}
nlohmann::json AoiStatsToJson(const AoiStats& stats);
// Errors start with `source_name` (and the line of the offending key) and name the key.
absl::StatusOr<AoiStats> ParseAoiStatsJson(std::string_view text, std::string_view source_name);
absl::StatusOr<AoiStats> ReadAoiStatsJson(const std::filesystem::path& path);
// Written atomically, 2-space indented.
absl::Status WriteAoiStatsJson(const AoiStats& stats, const std::filesystem::path& path);

}  // namespace a3d

#include "core/eval/aoi_stats.h"

#include <algorithm>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "core/eval/json_text.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d {
namespace {

using Json = nlohmann::json;
constexpr double kNsPerMs = 1e6;

// Blink samples and negative ids hit nothing.
int EffectiveRoi(const AoiSample& sample) {
  if (sample.event == GazeEventType::kBlink || sample.roi_id < 0) return -1;
  return sample.roi_id;
}

absl::Status CheckTimeOrder(const std::vector<AoiSample>& samples) {
  for (size_t i = 1; i < samples.size(); ++i) {
    if (samples[i].timestamp_ns < samples[i - 1].timestamp_ns) {
      return absl::InvalidArgumentError(absl::StrCat(
          "AOI sample ", i, ": timestamp ", samples[i].timestamp_ns,
          " ns is earlier than the previous ", samples[i - 1].timestamp_ns, " ns"));
    }
  }
  return absl::OkStatus();
}

int64_t MedianIntervalNs(const std::vector<AoiSample>& samples) {
  if (samples.size() < 2) return 0;
  std::vector<int64_t> intervals;
  intervals.reserve(samples.size() - 1);
  for (size_t i = 1; i < samples.size(); ++i) {
    intervals.push_back(samples[i].timestamp_ns - samples[i - 1].timestamp_ns);
  }
  std::nth_element(intervals.begin(), intervals.begin() + intervals.size() / 2, intervals.end());
  return intervals[intervals.size() / 2];
}

// A sample lasts until the next one; the last sample lasts the median interval.
class SampleClock {
 public:
  explicit SampleClock(const std::vector<AoiSample>& samples)
      : samples_(samples), median_interval_ns_(MedianIntervalNs(samples)) {}
  int64_t Start(size_t i) const { return samples_[i].timestamp_ns; }
  int64_t End(size_t i) const {
    return i + 1 < samples_.size() ? samples_[i + 1].timestamp_ns
                                   : samples_[i].timestamp_ns + median_interval_ns_;
  }

 private:
  const std::vector<AoiSample>& samples_;
  int64_t median_interval_ns_;
};

// The ROI hit by most samples of [begin, end) (ties: the one hit first); -1 when samples
// hitting nothing are the most.
int MajorityRoi(const std::vector<AoiSample>& samples, size_t begin, size_t end) {
  std::map<int, std::pair<int, size_t>> count_and_first;  // roi -> (count, first index)
  for (size_t i = begin; i < end; ++i) {
    auto [it, inserted] = count_and_first.try_emplace(EffectiveRoi(samples[i]), 0, i);
    ++it->second.first;
  }
  int best_roi = -1;
  std::pair<int, size_t> best = {0, end};
  for (const auto& [roi, stats] : count_and_first) {
    if (stats.first > best.first || (stats.first == best.first && stats.second < best.second)) {
      best_roi = roi;
      best = stats;
    }
  }
  return best_roi;
}

void AddHitSamples(const std::vector<AoiSample>& samples, ParticipantAoiStats* stats) {
  for (const AoiSample& sample : samples) {
    const int roi = EffectiveRoi(sample);
    if (roi >= 0) ++(*stats)[roi].hit_samples;
  }
}

// A fixation is a maximal run of consecutive samples labelled fixation.
void AddFixations(const std::vector<AoiSample>& samples, ParticipantAoiStats* stats) {
  const int64_t first_sample_ns = samples.front().timestamp_ns;
  size_t i = 0;
  while (i < samples.size()) {
    if (samples[i].event != GazeEventType::kFixation) {
      ++i;
      continue;
    }
    size_t end = i;
    while (end < samples.size() && samples[end].event == GazeEventType::kFixation) ++end;
    const int roi = MajorityRoi(samples, i, end);
    if (roi >= 0) {
      RoiAoiStats& roi_stats = (*stats)[roi];
      ++roi_stats.fixation_count;
      if (!roi_stats.first_fixation_ms) {
        roi_stats.first_fixation_ms = (samples[i].timestamp_ns - first_sample_ns) / kNsPerMs;
      }
    }
    i = end;
  }
}

struct OpenDwell {
  size_t first = 0;  // sample indices of the first and last sample on the ROI
  size_t last = 0;
};

void CloseDwell(const OpenDwell& dwell, const SampleClock& clock, const AoiStatsOptions& options,
                RoiAoiStats* stats) {
  const double duration_ms = (clock.End(dwell.last) - clock.Start(dwell.first)) / kNsPerMs;
  if (duration_ms < options.min_dwell_ms) return;
  ++stats->dwell_count;
  stats->total_dwell_ms += duration_ms;
  stats->dwell_times_ms.push_back(duration_ms);
}

void AddDwells(const std::vector<AoiSample>& samples, const AoiStatsOptions& options,
               ParticipantAoiStats* stats) {
  const SampleClock clock(samples);
  const size_t max_step = static_cast<size_t>(options.max_bridged_gap_samples) + 1;
  std::map<int, OpenDwell> open;
  for (size_t i = 0; i < samples.size(); ++i) {
    const int roi = EffectiveRoi(samples[i]);
    if (roi < 0) continue;
    auto it = open.find(roi);
    if (it != open.end() && i - it->second.last <= max_step) {
      it->second.last = i;
      continue;
    }
    if (it != open.end()) CloseDwell(it->second, clock, options, &(*stats)[roi]);
    open[roi] = OpenDwell{i, i};
  }
  for (const auto& [roi, dwell] : open) CloseDwell(dwell, clock, options, &(*stats)[roi]);
}

}  // namespace

std::optional<GazeEventType> ParseGazeEventType(std::string_view name) {
  if (name == "fixation") return GazeEventType::kFixation;
  if (name == "saccade") return GazeEventType::kSaccade;
  if (name == "pursuit") return GazeEventType::kPursuit;
  if (name == "blink") return GazeEventType::kBlink;
  return std::nullopt;
}

std::string_view GazeEventTypeName(GazeEventType type) {
  switch (type) {
    case GazeEventType::kFixation: return "fixation";
    case GazeEventType::kSaccade: return "saccade";
    case GazeEventType::kPursuit: return "pursuit";
    case GazeEventType::kBlink: return "blink";
    case GazeEventType::kUnknown: break;
  }
  return "unknown";
}

absl::Status AoiStatsOptions::Validate() const {
  if (!(min_dwell_ms >= 0.0)) {
    return absl::InvalidArgumentError(absl::StrCat("min_dwell_ms must be >= 0, got ", min_dwell_ms));
  }
  if (max_bridged_gap_samples < 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "max_bridged_gap_samples must be >= 0, got ", max_bridged_gap_samples));
  }
  return absl::OkStatus();
}

absl::StatusOr<ParticipantAoiStats> ComputeAoiStats(const std::vector<AoiSample>& samples,
                                                    const AoiStatsOptions& options) {
  A3D_RETURN_IF_ERROR(options.Validate());
  A3D_RETURN_IF_ERROR(CheckTimeOrder(samples));
  ParticipantAoiStats stats;
  if (samples.empty()) return stats;
  AddHitSamples(samples, &stats);
  AddFixations(samples, &stats);
  AddDwells(samples, options, &stats);
  return stats;
}

// ---- JSON ----

nlohmann::json AoiStatsToJson(const AoiStats& stats) {
  Json participants = Json::object();
  for (const auto& [participant, rois] : stats.participants) {
    Json rois_json = Json::object();
    for (const auto& [roi, roi_stats] : rois) {
      rois_json[std::to_string(roi)] = {
          {"hit_samples", roi_stats.hit_samples},
          {"fixation_count", roi_stats.fixation_count},
          {"dwell_count", roi_stats.dwell_count},
          {"total_dwell_ms", roi_stats.total_dwell_ms},
          {"dwell_times_ms", roi_stats.dwell_times_ms},
          {"first_fixation_ms", roi_stats.first_fixation_ms ? Json(*roi_stats.first_fixation_ms)
                                                            : Json(nullptr)}};
    }
    participants[participant] = {{"rois", std::move(rois_json)}};
  }
  return {{"participants", std::move(participants)}};
}

namespace {

// Reads the typed members of one aoi_stats.json; every error names file, line and key.
class AoiStatsParser {
 public:
  explicit AoiStatsParser(const JsonText& text) : text_(text) {}

  absl::StatusOr<AoiStats> Parse() const {
    AoiStats stats;
    A3D_ASSIGN_OR_RETURN(const Json* participants,
                         Member(text_.root(), {}, "participants", Json::value_t::object));
    for (const auto& [participant, value] : participants->items()) {
      const JsonKeyPath path = {"participants", participant};
      A3D_ASSIGN_OR_RETURN(const Json* rois, Member(value, path, "rois", Json::value_t::object));
      A3D_ASSIGN_OR_RETURN(stats.participants[participant], ParseRois(*rois, AppendKey(path, "rois")));
    }
    return stats;
  }

 private:
  absl::StatusOr<const Json*> Member(const Json& object, const JsonKeyPath& path,
                                     const std::string& key, Json::value_t type) const {
    if (!object.is_object()) return text_.TypeError(path, "an object", object);
    const auto it = object.find(key);
    if (it == object.end()) return text_.Error(path, absl::StrCat("missing key '", key, "'"));
    if (it->type() != type && !(type == Json::value_t::number_float && it->is_number())) {
      return text_.TypeError(AppendKey(path, key), TypeName(type), *it);
    }
    return &*it;
  }

  static std::string_view TypeName(Json::value_t type) {
    switch (type) {
      case Json::value_t::object: return "an object";
      case Json::value_t::array: return "an array";
      case Json::value_t::number_unsigned: return "a non-negative integer";
      default: return "a number";
    }
  }

  absl::StatusOr<ParticipantAoiStats> ParseRois(const Json& rois, const JsonKeyPath& path) const {
    ParticipantAoiStats result;
    for (const auto& [key, value] : rois.items()) {
      int roi = 0;
      if (!absl::SimpleAtoi(key, &roi)) {
        return text_.Error(AppendKey(path, key), "ROI key must be an integer id");
      }
      A3D_ASSIGN_OR_RETURN(result[roi], ParseRoi(value, AppendKey(path, key)));
    }
    return result;
  }

  absl::StatusOr<int64_t> Count(const Json& object, const JsonKeyPath& path,
                                const std::string& key) const {
    A3D_ASSIGN_OR_RETURN(const Json* value, Member(object, path, key, Json::value_t::number_unsigned));
    return value->get<int64_t>();
  }

  absl::StatusOr<double> Number(const Json& object, const JsonKeyPath& path,
                                const std::string& key) const {
    A3D_ASSIGN_OR_RETURN(const Json* value, Member(object, path, key, Json::value_t::number_float));
    return value->get<double>();
  }

  absl::StatusOr<RoiAoiStats> ParseRoi(const Json& object, const JsonKeyPath& path) const {
    RoiAoiStats stats;
    A3D_ASSIGN_OR_RETURN(stats.hit_samples, Count(object, path, "hit_samples"));
    A3D_ASSIGN_OR_RETURN(stats.fixation_count, Count(object, path, "fixation_count"));
    A3D_ASSIGN_OR_RETURN(stats.dwell_count, Count(object, path, "dwell_count"));
    A3D_ASSIGN_OR_RETURN(stats.total_dwell_ms, Number(object, path, "total_dwell_ms"));
    A3D_ASSIGN_OR_RETURN(const Json* dwells,
                         Member(object, path, "dwell_times_ms", Json::value_t::array));
    for (const Json& dwell : *dwells) {
      if (!dwell.is_number()) {
        return text_.TypeError(AppendKey(path, "dwell_times_ms"), "an array of numbers", *dwells);
      }
      stats.dwell_times_ms.push_back(dwell.get<double>());
    }
    const auto first = object.find("first_fixation_ms");
    if (first == object.end()) return text_.Error(path, "missing key 'first_fixation_ms'");
    if (first->is_number()) {
      stats.first_fixation_ms = first->get<double>();
    } else if (!first->is_null()) {
      return text_.TypeError(AppendKey(path, "first_fixation_ms"), "a number or null", *first);
    }
    return stats;
  }

  const JsonText& text_;
};

}  // namespace

absl::StatusOr<AoiStats> ParseAoiStatsJson(std::string_view text, std::string_view source_name) {
  A3D_ASSIGN_OR_RETURN(const JsonText json, JsonText::Parse(text, source_name));
  return AoiStatsParser(json).Parse();
}

absl::StatusOr<AoiStats> ReadAoiStatsJson(const std::filesystem::path& path) {
  A3D_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  return ParseAoiStatsJson(text, path.string());
}

absl::Status WriteAoiStatsJson(const AoiStats& stats, const std::filesystem::path& path) {
  return WriteFileAtomically(path, AoiStatsToJson(stats).dump(2) + "\n");
}

}  // namespace a3d

#include "core/eval/aoi_compare.h"

#include <cmath>
#include <set>

namespace a3d {
namespace {

std::optional<double> MeanDwellMs(const RoiAoiStats& stats) {
  if (stats.dwell_times_ms.empty()) return std::nullopt;
  return stats.total_dwell_ms / static_cast<double>(stats.dwell_times_ms.size());
}

void AddOptional(const std::optional<double>& computed, const std::optional<double>& truth,
                 MeanAbsoluteDifference* difference) {
  if (computed && truth) difference->Add(*computed, *truth);
}

void CompareRoi(const RoiAoiStats& computed, const RoiAoiStats& truth, AoiComparison* comparison) {
  ++comparison->entries;
  comparison->hit_samples.Add(computed.hit_samples, truth.hit_samples);
  comparison->fixation_count.Add(computed.fixation_count, truth.fixation_count);
  comparison->dwell_count.Add(computed.dwell_count, truth.dwell_count);
  comparison->total_dwell_ms.Add(computed.total_dwell_ms, truth.total_dwell_ms);
  AddOptional(MeanDwellMs(computed), MeanDwellMs(truth), &comparison->mean_dwell_ms);
  AddOptional(computed.first_fixation_ms, truth.first_fixation_ms, &comparison->first_fixation_ms);
  if (computed.fixation_count == truth.fixation_count) ++comparison->fixation_count_equal;
  if (computed.dwell_count == truth.dwell_count) ++comparison->dwell_count_equal;
  if (computed.first_fixation_ms.has_value() == truth.first_fixation_ms.has_value()) {
    ++comparison->first_fixation_presence_equal;
  }
}

void CompareParticipant(const ParticipantAoiStats& computed, const ParticipantAoiStats& truth,
                        AoiComparison* comparison) {
  std::set<int> rois;
  for (const auto& [roi, stats] : computed) rois.insert(roi);
  for (const auto& [roi, stats] : truth) rois.insert(roi);
  const RoiAoiStats none;
  for (int roi : rois) {
    const auto c = computed.find(roi);
    const auto t = truth.find(roi);
    CompareRoi(c == computed.end() ? none : c->second, t == truth.end() ? none : t->second,
               comparison);
  }
}

}  // namespace

void MeanAbsoluteDifference::Add(double computed, double truth) {
  sum += std::abs(computed - truth);
  ++count;
}

std::optional<double> MeanAbsoluteDifference::Mean() const {
  if (count == 0) return std::nullopt;
  return sum / static_cast<double>(count);
}

AoiComparison CompareAoiStats(const AoiStats& computed, const AoiStats& truth) {
  AoiComparison comparison;
  for (const auto& [participant, true_rois] : truth.participants) {
    const auto it = computed.participants.find(participant);
    if (it == computed.participants.end()) {
      comparison.participants_missing.push_back(participant);
      continue;
    }
    comparison.participants_compared.push_back(participant);
    CompareParticipant(it->second, true_rois, &comparison);
  }
  for (const auto& [participant, rois] : computed.participants) {
    if (!truth.participants.contains(participant)) {
      comparison.participants_extra.push_back(participant);
    }
  }
  return comparison;
}

}  // namespace a3d

#include "core/gaze/fixations.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

namespace a3d::gaze {

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / M_PI;
}

namespace {

double Ms(int64_t ns) { return 1e-6 * static_cast<double>(ns); }

// Invalid stretches no longer than `max_gap_ms` between two valid samples become valid,
// their directions interpolated (slerp) by time; longer ones stay invalid.
std::vector<DirectionSample> FillGaps(std::vector<DirectionSample> samples, double max_gap_ms) {
  int previous_valid = -1;
  for (int i = 0; i < static_cast<int>(samples.size()); ++i) {
    if (!samples[i].valid) continue;
    if (previous_valid >= 0 && i - previous_valid > 1 &&
        Ms(samples[i].timestamp_ns - samples[previous_valid].timestamp_ns) <= max_gap_ms) {
      const DirectionSample& a = samples[previous_valid];
      const DirectionSample& b = samples[i];
      const Eigen::Quaterniond a_to_b = Eigen::Quaterniond::FromTwoVectors(a.direction_world, b.direction_world);
      for (int j = previous_valid + 1; j < i; ++j) {
        const double s = static_cast<double>(samples[j].timestamp_ns - a.timestamp_ns) /
                         static_cast<double>(b.timestamp_ns - a.timestamp_ns);
        samples[j].valid = true;
        samples[j].direction_world = (Eigen::Quaterniond::Identity().slerp(s, a_to_b) * a.direction_world).normalized();
      }
    }
    previous_valid = i;
  }
  return samples;
}

Fixation MakeFixation(const std::vector<DirectionSample>& samples, int first, int last) {
  Fixation fixation;
  fixation.first_sample = first;
  fixation.last_sample = last;
  fixation.start_ns = samples[first].timestamp_ns;
  fixation.end_ns = samples[last].timestamp_ns;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (int i = first; i <= last; ++i) {
    if (samples[i].valid) sum += samples[i].direction_world;
  }
  fixation.mean_direction_world = sum.normalized();
  return fixation;
}

// Angular velocity (deg/s) at sample i between the valid samples at about half the window
// before and after it; negative when it cannot be computed (an invalid neighbourhood).
double AngularVelocity(const std::vector<DirectionSample>& samples, int i, double window_ms) {
  if (!samples[i].valid) return -1;
  const int64_t half_ns = static_cast<int64_t>(0.5e6 * window_ms);
  int before = i, after = i;
  while (before > 0 && samples[before - 1].valid && samples[i].timestamp_ns - samples[before - 1].timestamp_ns <= half_ns) --before;
  while (after + 1 < static_cast<int>(samples.size()) && samples[after + 1].valid &&
         samples[after + 1].timestamp_ns - samples[i].timestamp_ns <= half_ns) {
    ++after;
  }
  if (before == after) {  // the window holds one sample: use the nearest valid neighbour
    if (after + 1 < static_cast<int>(samples.size()) && samples[after + 1].valid) {
      ++after;
    } else if (before > 0 && samples[before - 1].valid) {
      --before;
    } else {
      return -1;
    }
  }
  const double dt_s = 1e-9 * static_cast<double>(samples[after].timestamp_ns - samples[before].timestamp_ns);
  return AngleDeg(samples[before].direction_world, samples[after].direction_world) / dt_s;
}

}  // namespace

std::vector<Fixation> DetectFixationsIvt(const std::vector<DirectionSample>& input, const IvtOptions& options) {
  const std::vector<DirectionSample> samples = FillGaps(input, options.max_gap_fill_ms);
  const int count = static_cast<int>(samples.size());
  std::vector<bool> slow(count, false);
  for (int i = 0; i < count; ++i) {
    const double velocity = AngularVelocity(samples, i, options.velocity_window_ms);
    slow[i] = velocity >= 0 && velocity < options.velocity_threshold_deg_s;
  }
  std::vector<Fixation> fixations;
  for (int i = 0; i < count;) {
    if (!slow[i]) {
      ++i;
      continue;
    }
    int last = i;
    while (last + 1 < count && slow[last + 1]) ++last;
    fixations.push_back(MakeFixation(samples, i, last));
    i = last + 1;
  }
  if (options.merge_adjacent) {
    std::vector<Fixation> merged;
    for (const Fixation& fixation : fixations) {
      if (!merged.empty() && Ms(fixation.start_ns - merged.back().end_ns) <= options.merge_max_gap_ms &&
          AngleDeg(merged.back().mean_direction_world, fixation.mean_direction_world) <= options.merge_max_angle_deg) {
        merged.back() = MakeFixation(samples, merged.back().first_sample, fixation.last_sample);
      } else {
        merged.push_back(fixation);
      }
    }
    fixations = std::move(merged);
  }
  std::erase_if(fixations, [&](const Fixation& f) { return f.duration_ms() < options.min_duration_ms; });
  return fixations;
}

std::vector<Fixation> DetectFixationsIdt(const std::vector<DirectionSample>& samples, const IdtOptions& options) {
  const int count = static_cast<int>(samples.size());
  std::vector<Fixation> fixations;
  // Whether sample j stays within the dispersion of the window [first, j-1].
  auto fits = [&](int first, int j) {
    for (int k = first; k < j; ++k) {
      if (AngleDeg(samples[k].direction_world, samples[j].direction_world) > options.max_dispersion_deg) return false;
    }
    return true;
  };
  int first = 0;
  while (first < count) {
    if (!samples[first].valid) {
      ++first;
      continue;
    }
    int last = first;
    while (last + 1 < count && samples[last + 1].valid &&
           Ms(samples[last + 1].timestamp_ns - samples[first].timestamp_ns) <= options.max_duration_ms &&
           fits(first, last + 1)) {
      ++last;
    }
    if (Ms(samples[last].timestamp_ns - samples[first].timestamp_ns) >= options.min_duration_ms) {
      fixations.push_back(MakeFixation(samples, first, last));
      first = last + 1;
    } else {
      ++first;
    }
  }
  return fixations;
}

}  // namespace a3d::gaze

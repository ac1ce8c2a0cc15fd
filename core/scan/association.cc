#include "core/scan/association.h"

#include <algorithm>
#include <cstdlib>

namespace a3d {
namespace {

// Index of the depth image nearest to `timestamp_ns`; `depth` is non-empty and sorted.
size_t NearestIndex(const std::vector<TimedFile>& depth, int64_t timestamp_ns) {
  const auto after =
      std::lower_bound(depth.begin(), depth.end(), timestamp_ns,
                       [](const TimedFile& file, int64_t t) { return file.timestamp_ns < t; });
  if (after == depth.begin()) return 0;
  if (after == depth.end()) return depth.size() - 1;
  const auto before = after - 1;
  // <= keeps the earlier image on a tie, so the rule does not depend on search direction.
  const bool before_is_nearer =
      timestamp_ns - before->timestamp_ns <= after->timestamp_ns - timestamp_ns;
  return static_cast<size_t>((before_is_nearer ? before : after) - depth.begin());
}

}  // namespace

std::vector<RgbdFrame> AssociateNearest(const std::vector<TimedFile>& rgb,
                                        const std::vector<TimedFile>& depth,
                                        int64_t max_difference_ns) {
  std::vector<RgbdFrame> frames;
  if (depth.empty()) return frames;
  frames.reserve(rgb.size());
  for (size_t i = 0; i < rgb.size(); ++i) {
    const size_t j = NearestIndex(depth, rgb[i].timestamp_ns);
    const int64_t offset_ns = depth[j].timestamp_ns - rgb[i].timestamp_ns;
    if (std::llabs(offset_ns) > max_difference_ns) continue;
    frames.push_back(RgbdFrame{rgb[i].timestamp_ns, static_cast<int>(i), static_cast<int>(j),
                               rgb[i].path, depth[j].path, offset_ns});
  }
  return frames;
}

int64_t CountUnusedDepth(const std::vector<RgbdFrame>& frames, size_t depth_count) {
  std::vector<bool> used(depth_count, false);
  for (const RgbdFrame& frame : frames) {
    if (frame.depth_index >= 0 && static_cast<size_t>(frame.depth_index) < depth_count) {
      used[frame.depth_index] = true;
    }
  }
  return static_cast<int64_t>(std::count(used.begin(), used.end(), false));
}

std::vector<std::optional<Rigid3d>> PosesOfFrames(const std::vector<RgbdFrame>& frames,
                                                  std::vector<TimedPose> trajectory,
                                                  int64_t max_difference_ns) {
  std::sort(trajectory.begin(), trajectory.end(),
            [](const TimedPose& a, const TimedPose& b) { return a.timestamp_ns < b.timestamp_ns; });
  std::vector<std::optional<Rigid3d>> poses(frames.size());
  if (trajectory.empty()) return poses;
  for (size_t i = 0; i < frames.size(); ++i) {
    const int64_t t = frames[i].timestamp_ns;
    const auto after = std::lower_bound(trajectory.begin(), trajectory.end(), t,
                                        [](const TimedPose& p, int64_t time) { return p.timestamp_ns < time; });
    auto nearest = after;
    if (after == trajectory.end() || (after != trajectory.begin() && t - (after - 1)->timestamp_ns <= after->timestamp_ns - t)) {
      nearest = after - 1;
    }
    if (std::llabs(nearest->timestamp_ns - t) <= max_difference_ns) poses[i] = nearest->world_from_camera;
  }
  return poses;
}

}  // namespace a3d

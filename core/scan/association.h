#pragma once
// Pairs colour images with depth images by timestamp.
//
// Rule: each colour image takes the depth image nearest in time when |t_depth - t_rgb| <=
// max_difference_ns (ties go to the earlier depth image). Unlike TUM's associate.py, which
// matches greedily so that each depth image is used at most once, a depth image here may
// pair with several colour images: with the sensor's ~30 Hz streams and a 20 ms tolerance
// this differs only where a stream dropped a frame, and nearest-in-time is then the better
// depth for that colour image anyway.

#include <cstdint>
#include <optional>
#include <vector>

#include "core/scan/scan.h"

namespace a3d {

// TUM associate.py's default --max_difference (0.02 s).
inline constexpr int64_t kDefaultMaxAssociationDifferenceNs = 20'000'000;

// Both lists must be sorted by timestamp (the readers guarantee strictly increasing times).
// Returns one frame per associated colour image, in colour order.
std::vector<RgbdFrame> AssociateNearest(const std::vector<TimedFile>& rgb,
                                        const std::vector<TimedFile>& depth,
                                        int64_t max_difference_ns);

// Depth images that no frame uses.
int64_t CountUnusedDepth(const std::vector<RgbdFrame>& frames, size_t depth_count);

// A pose for each frame: the pose of `trajectory` (any order) nearest in time to the frame,
// when within `max_difference_ns` (TUM: 10 ms); nullopt otherwise (e.g. a frame SLAM lost).
std::vector<std::optional<Rigid3d>> PosesOfFrames(const std::vector<RgbdFrame>& frames,
                                                  std::vector<TimedPose> trajectory,
                                                  int64_t max_difference_ns);

}  // namespace a3d

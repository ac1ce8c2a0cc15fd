#pragma once
// Camera paths through the shop: the hand-held scanner's and each participant's head.
// Poses are world_from_camera with OpenCV camera axes (x right, y down, z forward).

#include <cstdint>
#include <functional>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry/rigid3.h"
#include "core/scan/scan.h"
#include "core/sim/scene.h"

namespace a3d::sim {

// Camera at `eye_world` looking at `target_world`, world z up.
Rigid3d LookAt(const Eigen::Vector3d& eye_world, const Eigen::Vector3d& target_world);

// A pose track sampled densely; Pose(t) interpolates (slerp) between samples.
class PoseTrack {
 public:
  PoseTrack() = default;
  explicit PoseTrack(std::vector<TimedPose> samples) : samples_(std::move(samples)) {}
  Rigid3d Pose(int64_t timestamp_ns) const;
  const std::vector<TimedPose>& samples() const { return samples_; }
  int64_t start_ns() const { return samples_.empty() ? 0 : samples_.front().timestamp_ns; }
  int64_t end_ns() const { return samples_.empty() ? 0 : samples_.back().timestamp_ns; }

 private:
  std::vector<TimedPose> samples_;
};

struct ScanPathOptions {
  double speed_m_s = 0.45;
  double height_m = 1.3;
  double sweep_period_s = 6.0;   // time to look from one shelf row to the other and back
  int passes = 2;                // along the aisle and back (revisits: loop closures)
  double turn_rate_deg_s = 45;   // turning around at aisle ends and between aisles
  int64_t start_ns = 1'000'000'000;
  absl::Status Validate() const;
};

// The scanner walks every aisle centre line (there and back), sweeping between the two
// shelf rows, turns around at the aisle ends and walks around the shelf ends to the next
// aisle, never turning faster than `turn_rate_deg_s`; sampled at 100 Hz.
absl::StatusOr<PoseTrack> MakeScanPath(const SimScene& scene, const ScanPathOptions& options);

struct ParticipantOptions {
  int targets = 6;               // products searched for
  int distractors_per_target = 2;
  double walk_speed_m_s = 0.8;
  double dwell_s = 2.5;          // time spent in front of each found product
  double eye_height_m = 1.62;
  // Mean angular speed of the head while it turns to the next thing to look at (its
  // smoothstep peak is 1.5x this); large gaze shifts reach 100-300 deg/s at the peak.
  double head_turn_deg_s = 100;
  int64_t start_ns = 1'000'000'000;
  uint32_t seed = 1;
  absl::Status Validate() const;
};

// A participant's plan: the head path and the points the eyes should visit, in order.
struct ParticipantPlan {
  PoseTrack head;                        // world_from_camera of the glasses' scene camera
  struct Target {
    Eigen::Vector3d p_world;
    int64_t earliest_ns;
    int roi_id;                          // -1 for a look-around point
  };
  std::vector<Target> targets;
  std::vector<int> searched_roi_ids;
};

absl::StatusOr<ParticipantPlan> MakeParticipantPlan(const SimScene& scene, const ParticipantOptions& options);

// Centre of an ROI's front face.
Eigen::Vector3d RoiCentre(const SimRoi& roi);

}  // namespace a3d::sim

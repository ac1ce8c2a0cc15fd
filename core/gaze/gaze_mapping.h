#pragma once
// Gaze samples cast into the mesh (the map-gaze stage of issue 7, first part): each sample is
// matched to the scene camera's pose at its own timestamp (gaze runs at 30-200 Hz, the video
// at 25-30 Hz), its pixel becomes a ray through the camera's own model (fisheye included),
// and the ray's nearest hit on the mesh is the 3D gaze point, so occluders are respected.
// Samples marked invalid, outside the image, or at times without a pose stay invalid; they
// are never mapped.

#include <cstdint>
#include <optional>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "core/camera/camera.h"
#include "core/capture/recording.h"
#include "core/geometry/rigid3.h"
#include "core/raycast/raycast_scene.h"
#include "core/scan/scan.h"

namespace a3d::gaze {

// The pose at `timestamp_ns` from poses in increasing time order: exact, or interpolated
// (linear in position, slerp in rotation) between the two poses around it when they are at
// most `max_gap_ns` apart. nullopt outside the poses' span or across a longer gap (a lost
// stretch of the recording is not bridged by invention).
std::optional<Rigid3d> InterpolatePose(const std::vector<TimedPose>& poses, int64_t timestamp_ns, int64_t max_gap_ns);

enum class GazeHitStatus { kHit, kInvalidSample, kOutsideImage, kNoPose, kNoSurface };

// "hit", "invalid_sample", "outside_image", "no_pose", "no_surface".
std::string_view GazeHitStatusName(GazeHitStatus status);

struct GazeHit {
  int64_t timestamp_ns = 0;
  GazeHitStatus status = GazeHitStatus::kInvalidSample;
  Eigen::Vector3d origin_world = Eigen::Vector3d::Zero();     // scene camera centre
  Eigen::Vector3d direction_world = Eigen::Vector3d::Zero();  // unit gaze ray; zero when unmapped
  Eigen::Vector3d point_world = Eigen::Vector3d::Zero();      // on the mesh; zero unless kHit
  int face = -1;
  double distance_m = 0;
  bool hit() const { return status == GazeHitStatus::kHit; }
};

struct GazeMappingOptions {
  // Largest time between the two frame poses a gaze sample is interpolated between (about
  // two frames at 30 Hz: one lost frame is bridged, a longer loss is not).
  int64_t max_pose_gap_ns = 70'000'000;
  double max_distance_m = 30;  // rays that hit nothing nearer are kNoSurface
};

// One GazeHit per sample, in the samples' order. `world_from_camera` are the scene
// camera's poses (the localized frames, in time order).
std::vector<GazeHit> MapGaze(const std::vector<GazeSample>& samples, const std::vector<TimedPose>& world_from_camera,
                             const Camera& scene_camera, const RaycastScene& mesh, const GazeMappingOptions& options);

}  // namespace a3d::gaze

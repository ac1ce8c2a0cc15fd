#pragma once
// Gaze samples cast into the mesh (the map-gaze stage of issue 7, first part): each sample is
// matched to the scene camera's pose at its own timestamp (gaze runs at 30-200 Hz, the video
// at 25-30 Hz), its pixel becomes a ray through the camera's own model (fisheye included),
// and the ray's nearest hit on the mesh is the 3D gaze point, so occluders are respected.
// Samples marked invalid, outside the image, or at times without a pose stay invalid; they
// are never mapped. With the scan's free space (core/fusion/free_space.h), a ray that reaches
// the mesh only through space the scan never observed (a hole in the mesh) is kUnobserved:
// its point is where that space begins, the nearest the unseen surface can be, and it has no
// face.

#include <cstdint>
#include <optional>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "core/camera/camera.h"
#include "core/capture/recording.h"
#include "core/fusion/free_space.h"
#include "core/geometry/rigid3.h"
#include "core/raycast/raycast_scene.h"
#include "core/scan/scan.h"

namespace a3d::gaze {

// The pose at `timestamp_ns` from poses in increasing time order: exact, or interpolated
// (linear in position, slerp in rotation) between the two poses around it when they are at
// most `max_gap_ns` apart. nullopt outside the poses' span or across a longer gap (a lost
// stretch of the recording is not bridged by invention).
std::optional<Rigid3d> InterpolatePose(const std::vector<TimedPose>& poses, int64_t timestamp_ns, int64_t max_gap_ns);

enum class GazeHitStatus { kHit, kInvalidSample, kOutsideImage, kNoPose, kNoSurface, kUnobserved };

// "hit", "invalid_sample", "outside_image", "no_pose", "no_surface", "unobserved".
std::string_view GazeHitStatusName(GazeHitStatus status);

struct GazeHit {
  int64_t timestamp_ns = 0;
  GazeHitStatus status = GazeHitStatus::kInvalidSample;
  Eigen::Vector3d origin_world = Eigen::Vector3d::Zero();     // scene camera centre
  Eigen::Vector3d direction_world = Eigen::Vector3d::Zero();  // unit gaze ray; zero when unmapped
  // On the mesh (kHit) or where unobserved space begins (kUnobserved); zero otherwise.
  Eigen::Vector3d point_world = Eigen::Vector3d::Zero();
  int face = -1;  // kHit only
  double distance_m = 0;
  bool hit() const { return status == GazeHitStatus::kHit; }
  bool has_point() const { return status == GazeHitStatus::kHit || status == GazeHitStatus::kUnobserved; }
};

struct GazeMappingOptions {
  // Largest time between the two frame poses a gaze sample is interpolated between (about
  // two frames at 30 Hz: one lost frame is bridged, a longer loss is not).
  int64_t max_pose_gap_ns = 70'000'000;
  double max_distance_m = 30;  // rays that hit nothing nearer are kNoSurface
  fusion::UnobservedCheckOptions unobserved;
};

// One GazeHit per sample, in the samples' order. `world_from_camera` are the scene
// camera's poses (the localized frames, in time order). `free_space`: the scan's observed
// free space, or null to take every mesh hit as it is.
std::vector<GazeHit> MapGaze(const std::vector<GazeSample>& samples, const std::vector<TimedPose>& world_from_camera,
                             const Camera& scene_camera, const RaycastScene& mesh, const GazeMappingOptions& options,
                             const fusion::FreeSpaceGrid* free_space = nullptr);

// The surface a ray from `origin` along the unit `direction` meets: the mesh's hit, or, with
// `free_space`, where unobserved space begins when the hit lies behind a hole (then `face`
// is -1 and `unobserved` true). nullopt when the mesh has nothing within max_distance_m.
// MapGaze casts every sample's ray with it, map-gaze each fixation's mean ray.
struct SurfacePoint {
  double distance_m = 0;
  int face = -1;
  bool unobserved = false;
};
std::optional<SurfacePoint> CastGazeRay(const Eigen::Vector3d& origin_world, const Eigen::Vector3d& direction_world,
                                        const RaycastScene& mesh, const GazeMappingOptions& options,
                                        const fusion::FreeSpaceGrid* free_space);

}  // namespace a3d::gaze

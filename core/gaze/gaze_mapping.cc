#include "core/gaze/gaze_mapping.h"

#include <algorithm>

#include <Eigen/Geometry>

namespace a3d::gaze {

std::optional<Rigid3d> InterpolatePose(const std::vector<TimedPose>& poses, int64_t timestamp_ns, int64_t max_gap_ns) {
  auto after = std::lower_bound(poses.begin(), poses.end(), timestamp_ns,
                                [](const TimedPose& pose, int64_t t) { return pose.timestamp_ns < t; });
  if (after == poses.end()) return std::nullopt;
  if (after->timestamp_ns == timestamp_ns) return after->world_from_camera;
  if (after == poses.begin()) return std::nullopt;
  const TimedPose& before = *(after - 1);
  const int64_t gap_ns = after->timestamp_ns - before.timestamp_ns;
  if (gap_ns > max_gap_ns) return std::nullopt;
  const double s = static_cast<double>(timestamp_ns - before.timestamp_ns) / static_cast<double>(gap_ns);
  const Rigid3d& a = before.world_from_camera;
  const Rigid3d& b = after->world_from_camera;
  return Rigid3d(a.rotation.slerp(s, b.rotation), (1 - s) * a.translation + s * b.translation);
}

std::string_view GazeHitStatusName(GazeHitStatus status) {
  switch (status) {
    case GazeHitStatus::kHit:
      return "hit";
    case GazeHitStatus::kInvalidSample:
      return "invalid_sample";
    case GazeHitStatus::kOutsideImage:
      return "outside_image";
    case GazeHitStatus::kNoPose:
      return "no_pose";
    case GazeHitStatus::kNoSurface:
      return "no_surface";
  }
  return "invalid_sample";
}

namespace {

GazeHit MapSample(const GazeSample& sample, const std::vector<TimedPose>& poses, const Camera& camera,
                  const RaycastScene& mesh, const GazeMappingOptions& options) {
  GazeHit hit;
  hit.timestamp_ns = sample.timestamp_ns;
  if (!sample.valid || !sample.gaze_px.allFinite()) return hit;
  hit.status = GazeHitStatus::kOutsideImage;
  if (!camera.IsInImage(sample.gaze_px)) return hit;
  const std::optional<Eigen::Vector3d> ray_camera = camera.PixelToRay(sample.gaze_px);
  if (!ray_camera) return hit;
  hit.status = GazeHitStatus::kNoPose;
  const std::optional<Rigid3d> world_from_camera = InterpolatePose(poses, sample.timestamp_ns, options.max_pose_gap_ns);
  if (!world_from_camera) return hit;
  hit.origin_world = world_from_camera->translation;
  hit.direction_world = (world_from_camera->rotation * *ray_camera).normalized();
  const RayHit cast = mesh.Cast(hit.origin_world.cast<float>(), hit.direction_world.cast<float>(), 0,
                                static_cast<float>(options.max_distance_m));
  hit.status = GazeHitStatus::kNoSurface;
  if (!cast.hit()) return hit;
  hit.status = GazeHitStatus::kHit;
  hit.face = cast.face_id;
  hit.distance_m = cast.distance_m;
  hit.point_world = hit.origin_world + cast.distance_m * hit.direction_world;
  return hit;
}

}  // namespace

std::vector<GazeHit> MapGaze(const std::vector<GazeSample>& samples, const std::vector<TimedPose>& world_from_camera,
                             const Camera& scene_camera, const RaycastScene& mesh, const GazeMappingOptions& options) {
  std::vector<GazeHit> hits;
  hits.reserve(samples.size());
  for (const GazeSample& sample : samples) hits.push_back(MapSample(sample, world_from_camera, scene_camera, mesh, options));
  return hits;
}

}  // namespace a3d::gaze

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
    case GazeHitStatus::kUnobserved:
      return "unobserved";
  }
  return "invalid_sample";
}

std::optional<SurfacePoint> CastGazeRay(const Eigen::Vector3d& origin_world, const Eigen::Vector3d& direction_world,
                                        const RaycastScene& mesh, const GazeMappingOptions& options,
                                        const fusion::FreeSpaceGrid* free_space) {
  const RayHit cast = mesh.Cast(origin_world.cast<float>(), direction_world.cast<float>(), 0,
                                static_cast<float>(options.max_distance_m));
  if (!cast.hit()) return std::nullopt;
  SurfacePoint surface{cast.distance_m, cast.face_id, false};
  if (free_space == nullptr) return surface;
  // A hole is in a surface, so where the ray enters it lies near the mesh (the hole's edge);
  // unobserved air the scan never looked through (above its camera's height, round an
  // aisle's end) is farther from everything.
  const auto at_a_surface = [&](double t_m) {
    const Eigen::Vector3d entry = origin_world + t_m * direction_world;
    return mesh.Closest(entry.cast<float>(), static_cast<float>(options.unobserved.max_edge_distance_m)).found();
  };
  const std::optional<double> unobserved_from_m =
      free_space->ThroughUnobserved(origin_world, direction_world, cast.distance_m, cast.normal_world.cast<double>(),
                                    options.unobserved, at_a_surface);
  if (unobserved_from_m) surface = {*unobserved_from_m, -1, true};
  return surface;
}

namespace {

GazeHit MapSample(const GazeSample& sample, const std::vector<TimedPose>& poses, const Camera& camera,
                  const RaycastScene& mesh, const GazeMappingOptions& options, const fusion::FreeSpaceGrid* free_space) {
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
  const std::optional<SurfacePoint> surface = CastGazeRay(hit.origin_world, hit.direction_world, mesh, options, free_space);
  hit.status = GazeHitStatus::kNoSurface;
  if (!surface) return hit;
  hit.status = surface->unobserved ? GazeHitStatus::kUnobserved : GazeHitStatus::kHit;
  hit.face = surface->face;
  hit.distance_m = surface->distance_m;
  hit.point_world = hit.origin_world + surface->distance_m * hit.direction_world;
  return hit;
}

}  // namespace

std::vector<GazeHit> MapGaze(const std::vector<GazeSample>& samples, const std::vector<TimedPose>& world_from_camera,
                             const Camera& scene_camera, const RaycastScene& mesh, const GazeMappingOptions& options,
                             const fusion::FreeSpaceGrid* free_space) {
  std::vector<GazeHit> hits;
  hits.reserve(samples.size());
  for (const GazeSample& sample : samples) {
    hits.push_back(MapSample(sample, world_from_camera, scene_camera, mesh, options, free_space));
  }
  return hits;
}

}  // namespace a3d::gaze

#pragma once
// Ray casting and closest-point queries against a triangle mesh (Embree behind a pimpl, as
// Open3D's RaycastingScene). Gaze mapping casts gaze rays; the renderer casts pixel and
// shadow rays; evaluation asks for the nearest surface point. All queries are const and
// safe to call from several threads at once once the scene is created.

#include <limits>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/mesh/triangle_mesh.h"

namespace a3d {

struct RayHit {
  float distance_m = std::numeric_limits<float>::infinity();  // along the unit direction
  int face_id = -1;
  // Position in the face: p = (1 - u - v) * a + u * b + v * c for face (a, b, c).
  Eigen::Vector2f barycentric_uv = Eigen::Vector2f::Zero();
  // The face's geometric normal (Embree's Ng: not unit length, either side).
  Eigen::Vector3f normal_world = Eigen::Vector3f::Zero();
  bool hit() const { return face_id >= 0; }
};

struct ClosestPoint {
  Eigen::Vector3f p_world = Eigen::Vector3f::Zero();
  int face_id = -1;  // -1: no surface within the search distance
  float distance_m = std::numeric_limits<float>::infinity();
  bool found() const { return face_id >= 0; }
};

class RaycastScene {
 public:
  // Copies the mesh into an Embree scene and builds its BVH. Fails for face indices out of
  // range and for Embree errors (device creation, memory). A mesh without faces is allowed
  // (nothing is ever hit).
  static absl::StatusOr<std::unique_ptr<RaycastScene>> Create(
      const std::vector<Eigen::Vector3f>& vertices, const std::vector<Eigen::Vector3i>& faces);
  static absl::StatusOr<std::unique_ptr<RaycastScene>> Create(const TriangleMesh& mesh);

  ~RaycastScene();
  RaycastScene(const RaycastScene&) = delete;
  RaycastScene& operator=(const RaycastScene&) = delete;

  // The first hit along origin + t * direction / |direction| with t in [t_min, t_max]
  // (metres). A zero or non-finite direction hits nothing.
  RayHit Cast(const Eigen::Vector3f& origin_world, const Eigen::Vector3f& direction_world,
              float t_min = 0, float t_max = std::numeric_limits<float>::infinity()) const;

  // Cast for each (origins[i], directions[i]); `hits` is resized to match. Uses Embree's
  // 16-ray packets (see docs/benchmarks.md for the comparison with single rays).
  void CastBatch(const std::vector<Eigen::Vector3f>& origins,
                 const std::vector<Eigen::Vector3f>& directions, std::vector<RayHit>* hits) const;

  // Whether any surface lies along the ray within (0, t_max] metres (shadow rays).
  bool Occluded(const Eigen::Vector3f& origin_world, const Eigen::Vector3f& direction_world,
                float t_max) const;

  // The nearest surface point to p_world within max_distance_m (exact point-triangle
  // distance over the faces whose bounds reach the search sphere).
  ClosestPoint Closest(const Eigen::Vector3f& p_world,
                       float max_distance_m = std::numeric_limits<float>::infinity()) const;

  int num_faces() const;
  const std::vector<Eigen::Vector3f>& vertices() const;
  const std::vector<Eigen::Vector3i>& faces() const;

 private:
  struct Impl;
  explicit RaycastScene(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace a3d

#pragma once
// Test helpers for core/fusion (header-only: every .cc in this folder that is not a test is
// library source). Depth images are rendered analytically by casting each pixel's ray.

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <set>
#include <tuple>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

#include "core/camera/camera.h"
#include "core/features/features.h"
#include "core/fusion/tsdf_volume.h"
#include "core/geometry/rigid3.h"
#include "core/mesh/triangle_mesh.h"

namespace a3d::fusion::testing {

// 160 x 120 pinhole: small enough that a test integrates dozens of frames in milliseconds.
inline Camera SmallCamera(double focal_px = 100) {
  return Camera::Pinhole(160, 120, focal_px, focal_px, 79.5, 59.5);
}

// world_from_camera of a camera at `eye` looking at `target` (OpenCV axes: z forward, y
// down), with `down` the world direction that should appear downwards in the image.
inline Rigid3d LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                      Eigen::Vector3d down = Eigen::Vector3d::UnitY()) {
  const Eigen::Vector3d z = (target - eye).normalized();
  if (std::abs(z.dot(down.normalized())) > 0.99) down = Eigen::Vector3d::UnitX();
  const Eigen::Vector3d x = down.cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d rotation;
  rotation << x, y, z;
  return Rigid3d(Eigen::Quaterniond(rotation), eye);
}

// Depth (z in the camera, metres) of the first hit of each pixel's ray with `hit`, a function
// (origin_world, unit direction_world) -> distance along the ray or a negative value for none.
template <typename Hit>
features::DepthImage RenderDepth(const Camera& camera, const Rigid3d& world_from_camera, Hit hit) {
  features::DepthImage depth;
  depth.width = camera.width;
  depth.height = camera.height;
  depth.depth_m.assign(static_cast<size_t>(camera.width) * camera.height, 0.0f);
  const Eigen::Matrix3d rotation = world_from_camera.rotation.toRotationMatrix();
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const std::optional<Eigen::Vector3d> ray = camera.PixelToRay(Eigen::Vector2d(u, v));
      if (!ray) continue;
      const double t = hit(world_from_camera.translation, rotation * *ray);
      if (t > 0) depth.depth_m[static_cast<size_t>(v) * camera.width + u] = static_cast<float>(t * ray->z());
    }
  }
  return depth;
}

inline features::DepthImage RenderSphere(const Camera& camera, const Rigid3d& world_from_camera,
                                         const Eigen::Vector3d& centre, double radius) {
  return RenderDepth(camera, world_from_camera, [&](const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
    const double b = d.dot(o - centre);
    const double disc = b * b - ((o - centre).squaredNorm() - radius * radius);
    return disc < 0 ? -1.0 : -b - std::sqrt(disc);
  });
}

// The plane {p : normal . p = offset}.
inline features::DepthImage RenderPlane(const Camera& camera, const Rigid3d& world_from_camera,
                                        const Eigen::Vector3d& normal, double offset) {
  return RenderDepth(camera, world_from_camera, [&](const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
    const double denominator = normal.dot(d);
    return std::abs(denominator) < 1e-12 ? -1.0 : (offset - normal.dot(o)) / denominator;
  });
}

inline RgbImage UniformRgb(const Camera& camera, uint8_t r, uint8_t g, uint8_t b) {
  RgbImage image;
  image.width = camera.width;
  image.height = camera.height;
  image.rgb.resize(3 * static_cast<size_t>(camera.width) * camera.height);
  for (size_t i = 0; i < image.rgb.size(); i += 3) {
    image.rgb[i] = r;
    image.rgb[i + 1] = g;
    image.rgb[i + 2] = b;
  }
  return image;
}

// Unit directions spread over the sphere (Fibonacci lattice), deterministic.
inline std::vector<Eigen::Vector3d> SphereDirections(int count) {
  std::vector<Eigen::Vector3d> directions;
  const double golden_angle = M_PI * (3 - std::sqrt(5.0));
  for (int i = 0; i < count; ++i) {
    const double z = 1 - 2 * (i + 0.5) / count;
    const double r = std::sqrt(1 - z * z);
    directions.emplace_back(r * std::cos(golden_angle * i), r * std::sin(golden_angle * i), z);
  }
  return directions;
}

// Undirected edges used by exactly one face (holes, cracks, open borders).
inline int CountBoundaryEdges(const TriangleMesh& mesh) {
  std::map<std::pair<int, int>, int> uses;
  for (const Eigen::Vector3i& f : mesh.faces) {
    for (int e = 0; e < 3; ++e) {
      const int a = f[e], b = f[(e + 1) % 3];
      ++uses[{std::min(a, b), std::max(a, b)}];
    }
  }
  return static_cast<int>(std::count_if(uses.begin(), uses.end(), [](const auto& u) { return u.second == 1; }));
}

// Directed edges used twice: two neighbouring faces wound the same way (inconsistent
// orientation) or more than two faces on an edge.
inline int CountRepeatedDirectedEdges(const TriangleMesh& mesh) {
  std::map<std::pair<int, int>, int> uses;
  for (const Eigen::Vector3i& f : mesh.faces) {
    for (int e = 0; e < 3; ++e) ++uses[{f[e], f[(e + 1) % 3]}];
  }
  return static_cast<int>(std::count_if(uses.begin(), uses.end(), [](const auto& u) { return u.second > 1; }));
}

// Vertices at exactly the position of an earlier vertex.
inline int CountDuplicateVertices(const TriangleMesh& mesh) {
  std::set<std::tuple<float, float, float>> seen;
  int duplicates = 0;
  for (const Eigen::Vector3f& v : mesh.vertices) {
    if (!seen.insert({v.x(), v.y(), v.z()}).second) ++duplicates;
  }
  return duplicates;
}

inline bool SameBits(const TsdfVoxel& a, const TsdfVoxel& b) {
  return std::memcmp(&a.tsdf, &b.tsdf, sizeof(float)) == 0 &&
         std::memcmp(&a.weight, &b.weight, sizeof(float)) == 0 && a.rgb == b.rgb;
}

}  // namespace a3d::fusion::testing

#pragma once
// A plain triangle mesh in the world frame (metres) with optional per-vertex colours and
// per-face ROI and visibility labels, and the geometry every consumer of meshes needs:
// face areas and normals, and area-weighted surface sampling for evaluation.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"

namespace a3d {

struct TriangleMesh {
  std::vector<Eigen::Vector3f> vertices;  // p_world, metres
  // Vertex indices, counter-clockwise seen from outside: normal = (b - a) x (c - a).
  std::vector<Eigen::Vector3i> faces;
  // Optional: empty or one RGB colour per vertex.
  std::vector<Eigen::Matrix<uint8_t, 3, 1>> vertex_colors;
  // Optional: empty or one ROI id per face; -1 = no ROI.
  std::vector<int> face_roi;
  // Optional: empty or one flag per face; 1 = seen by the scan, 0 = never observed.
  std::vector<uint8_t> face_visible;
};

// Checks that every face index is in range and the optional attributes are empty or have
// one entry per vertex / face. Messages name the offending face or attribute.
absl::Status ValidateMesh(const TriangleMesh& mesh);
// The index part of ValidateMesh: every index of every face in [0, num_vertices).
absl::Status ValidateFaceIndices(const std::vector<Eigen::Vector3i>& faces, size_t num_vertices);

// Unit normal (b - a) x (c - a) of face `face`; zero for a degenerate triangle.
Eigen::Vector3f FaceNormal(const TriangleMesh& mesh, int face);

// The point of triangle (a, b, c) nearest to `p`, exactly (Ericson, Real-Time Collision
// Detection, 5.1.5: Voronoi regions of vertices, edges and the face). Degenerate triangles
// give the nearest point of their edges.
Eigen::Vector3f ClosestPointOnTriangle(const Eigen::Vector3f& p, const Eigen::Vector3f& a,
                                       const Eigen::Vector3f& b, const Eigen::Vector3f& c);

// Area of each face in square metres (computed in double).
std::vector<double> FaceAreas(const TriangleMesh& mesh);
double SurfaceArea(const TriangleMesh& mesh);

// Points on the surface, about one per spacing_m^2 of area (round(area / spacing_m^2)),
// spread by area: systematic sampling of the cumulative face area gives each face
// floor or ceil of its expected count, and each point is uniform inside its triangle.
// Deterministic for a seed (own generator arithmetic, not std:: distributions, so results
// do not change with the standard library). `face_of_sample` (optional) receives the face
// of each point. An empty or zero-area mesh, or spacing_m <= 0, gives no points.
std::vector<Eigen::Vector3f> SampleSurface(const TriangleMesh& mesh, double spacing_m,
                                           uint32_t seed, std::vector<int>* face_of_sample);

}  // namespace a3d

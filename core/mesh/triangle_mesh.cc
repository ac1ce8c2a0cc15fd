#include "core/mesh/triangle_mesh.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Geometry>

#include "absl/strings/str_cat.h"
#include "core/util/status.h"

namespace a3d {
namespace {

absl::Status CheckAttributeSize(size_t size, size_t expected, const char* attribute,
                                const char* per) {
  if (size == 0 || size == expected) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat("mesh ", attribute, " has ", size,
                                                 " entries, expected 0 or one per ", per, " (",
                                                 expected, ")"));
}

// Uniform in [0, 1) from the top 53 bits of a 64-bit draw: the same on every platform.
double UniformUnit(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

// A uniformly distributed point in face `face` (the square-root barycentric mapping).
Eigen::Vector3f UniformPointInFace(const TriangleMesh& mesh, int face, std::mt19937_64& rng) {
  const double root = std::sqrt(UniformUnit(rng));
  const double r2 = UniformUnit(rng);
  const Eigen::Vector3i& f = mesh.faces[face];
  const Eigen::Vector3d a = mesh.vertices[f[0]].cast<double>();
  const Eigen::Vector3d b = mesh.vertices[f[1]].cast<double>();
  const Eigen::Vector3d c = mesh.vertices[f[2]].cast<double>();
  return ((1 - root) * a + root * (1 - r2) * b + root * r2 * c).cast<float>();
}

Eigen::Vector3f ClosestPointOnSegment(const Eigen::Vector3f& p, const Eigen::Vector3f& start,
                                      const Eigen::Vector3f& end) {
  const Eigen::Vector3f d = end - start;
  const float length2 = d.squaredNorm();
  const float t = length2 > 0 ? std::clamp((p - start).dot(d) / length2, 0.0f, 1.0f) : 0.0f;
  return start + t * d;
}

// A zero-area triangle is its three edges.
Eigen::Vector3f ClosestPointOnDegenerateTriangle(const Eigen::Vector3f& p, const Eigen::Vector3f& a,
                                                 const Eigen::Vector3f& b, const Eigen::Vector3f& c) {
  Eigen::Vector3f best = ClosestPointOnSegment(p, a, b);
  for (const Eigen::Vector3f& q : {ClosestPointOnSegment(p, b, c), ClosestPointOnSegment(p, c, a)}) {
    if ((q - p).squaredNorm() < (best - p).squaredNorm()) best = q;
  }
  return best;
}

}  // namespace

absl::Status ValidateFaceIndices(const std::vector<Eigen::Vector3i>& faces, size_t num_vertices) {
  for (size_t f = 0; f < faces.size(); ++f) {
    for (int corner = 0; corner < 3; ++corner) {
      const int index = faces[f][corner];
      if (index < 0 || static_cast<size_t>(index) >= num_vertices) {
        return absl::InvalidArgumentError(absl::StrCat("mesh face ", f, " has vertex index ",
                                                       index, ", mesh has ", num_vertices,
                                                       " vertices"));
      }
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateMesh(const TriangleMesh& mesh) {
  A3D_RETURN_IF_ERROR(ValidateFaceIndices(mesh.faces, mesh.vertices.size()));
  const size_t num_faces = mesh.faces.size();
  A3D_RETURN_IF_ERROR(CheckAttributeSize(mesh.vertex_colors.size(), mesh.vertices.size(),
                                         "vertex_colors", "vertex"));
  A3D_RETURN_IF_ERROR(CheckAttributeSize(mesh.face_roi.size(), num_faces, "face_roi", "face"));
  return CheckAttributeSize(mesh.face_visible.size(), num_faces, "face_visible", "face");
}

Eigen::Vector3f FaceNormal(const TriangleMesh& mesh, int face) {
  const Eigen::Vector3i& f = mesh.faces[face];
  const Eigen::Vector3f& a = mesh.vertices[f[0]];
  const Eigen::Vector3f normal = (mesh.vertices[f[1]] - a).cross(mesh.vertices[f[2]] - a);
  const float norm = normal.norm();
  return norm > 0 ? Eigen::Vector3f(normal / norm) : Eigen::Vector3f::Zero();
}

Eigen::Vector3f ClosestPointOnTriangle(const Eigen::Vector3f& p, const Eigen::Vector3f& a,
                                       const Eigen::Vector3f& b, const Eigen::Vector3f& c) {
  const Eigen::Vector3f ab = b - a, ac = c - a, ap = p - a;
  if (ab.cross(ac).squaredNorm() <= 1e-30f) return ClosestPointOnDegenerateTriangle(p, a, b, c);
  const float d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Eigen::Vector3f bp = p - b;
  const float d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const float vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
  const Eigen::Vector3f cp = p - c;
  const float d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const float vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
  const float va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  }
  const float sum = va + vb + vc;
  return a + ab * (vb / sum) + ac * (vc / sum);
}

std::vector<double> FaceAreas(const TriangleMesh& mesh) {
  std::vector<double> areas(mesh.faces.size());
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const Eigen::Vector3i& face = mesh.faces[f];
    const Eigen::Vector3d a = mesh.vertices[face[0]].cast<double>();
    const Eigen::Vector3d ab = mesh.vertices[face[1]].cast<double>() - a;
    const Eigen::Vector3d ac = mesh.vertices[face[2]].cast<double>() - a;
    areas[f] = 0.5 * ab.cross(ac).norm();
  }
  return areas;
}

double SurfaceArea(const TriangleMesh& mesh) {
  double total = 0;
  for (double area : FaceAreas(mesh)) total += area;
  return total;
}

std::vector<Eigen::Vector3f> SampleSurface(const TriangleMesh& mesh, double spacing_m,
                                           uint32_t seed, std::vector<int>* face_of_sample) {
  std::vector<Eigen::Vector3f> points;
  if (face_of_sample != nullptr) face_of_sample->clear();
  const std::vector<double> areas = FaceAreas(mesh);
  double total = 0;
  for (double area : areas) total += area;
  if (!(spacing_m > 0) || !(total > 0)) return points;
  const int64_t count = std::llround(total / (spacing_m * spacing_m));
  if (count <= 0) return points;
  std::mt19937_64 rng(seed);
  const double step = total / static_cast<double>(count);
  double next = UniformUnit(rng) * step;  // position of the next sample on the area axis
  double face_end = 0;
  points.reserve(count);
  for (size_t f = 0; f < areas.size() && static_cast<int64_t>(points.size()) < count; ++f) {
    face_end += areas[f];
    for (; next < face_end && static_cast<int64_t>(points.size()) < count; next += step) {
      points.push_back(UniformPointInFace(mesh, static_cast<int>(f), rng));
      if (face_of_sample != nullptr) face_of_sample->push_back(static_cast<int>(f));
    }
  }
  return points;
}

}  // namespace a3d

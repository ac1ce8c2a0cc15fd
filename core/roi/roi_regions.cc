// The parts of roi_projection.h that work on the mesh alone: connected components and their
// areas and centroids, the faces manual 3D ROIs cover, the point-in-polygon test.

#include "core/roi/roi_regions.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/roi/roi_projection.h"

namespace a3d::roi {
namespace {

Eigen::Vector3d Corner(const TriangleMesh& mesh, int face, int k) {
  return mesh.vertices[mesh.faces[face][k]].cast<double>();
}

double TriangleArea(const TriangleMesh& mesh, int face) {
  const Eigen::Vector3d a = Corner(mesh, face, 0);
  return 0.5 * (Corner(mesh, face, 1) - a).cross(Corner(mesh, face, 2) - a).norm();
}

int FindRoot(std::vector<int>& parent, int i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];  // path halving
    i = parent[i];
  }
  return i;
}

RoiComponent Summarize(const TriangleMesh& mesh, const std::vector<int>& faces) {
  RoiComponent component;
  component.faces = static_cast<int>(faces.size());
  Eigen::Vector3d weighted = Eigen::Vector3d::Zero(), plain = Eigen::Vector3d::Zero();
  for (const int face : faces) {
    const double area = TriangleArea(mesh, face);
    const Eigen::Vector3d centroid = FaceCentroid(mesh, face);
    component.area_m2 += area;
    weighted += area * centroid;
    plain += centroid;
  }
  // Degenerate faces only (no area): the plain mean still says where they are.
  component.centroid_world = component.area_m2 > 0 ? Eigen::Vector3d(weighted / component.area_m2)
                                                   : Eigen::Vector3d(plain / std::max<size_t>(1, faces.size()));
  return component;
}

std::string ManualName(const ManualRoi3d& manual) {
  return manual.name.empty() ? absl::StrCat("manual ROI ", manual.roi_id) : manual.name;
}

bool AllFinite(const std::vector<Eigen::Vector3d>& points) {
  return std::all_of(points.begin(), points.end(), [](const Eigen::Vector3d& p) { return p.allFinite(); });
}

absl::StatusOr<std::vector<int>> ManualFaceSet(const TriangleMesh& mesh, const ManualRoi3d& manual) {
  if (manual.faces.empty()) return absl::InvalidArgumentError(absl::StrCat(ManualName(manual), ": no faces listed"));
  for (const int face : manual.faces) {
    if (face < 0 || face >= static_cast<int>(mesh.faces.size())) {
      return absl::InvalidArgumentError(absl::StrCat(ManualName(manual), ": face ", face,
                                                     " is not a face of the mesh (", mesh.faces.size(), " faces)"));
    }
  }
  std::vector<int> faces = manual.faces;
  std::sort(faces.begin(), faces.end());
  faces.erase(std::unique(faces.begin(), faces.end()), faces.end());
  return faces;
}

absl::StatusOr<std::vector<int>> ManualBox(const TriangleMesh& mesh, const ManualRoi3d& manual) {
  if (!manual.box_min_world.allFinite() || !manual.box_max_world.allFinite()) {
    return absl::InvalidArgumentError(absl::StrCat(ManualName(manual), ": the box's corners must be finite"));
  }
  for (int axis = 0; axis < 3; ++axis) {
    if (manual.box_min_world[axis] > manual.box_max_world[axis]) {
      return absl::InvalidArgumentError(absl::StrFormat("%s: box min %c %g is above box max %c %g", ManualName(manual),
                                                        "xyz"[axis], manual.box_min_world[axis], "xyz"[axis],
                                                        manual.box_max_world[axis]));
    }
  }
  std::vector<int> faces;
  for (int face = 0; face < static_cast<int>(mesh.faces.size()); ++face) {
    const Eigen::Vector3d c = FaceCentroid(mesh, face);
    if ((c.array() >= manual.box_min_world.array()).all() && (c.array() <= manual.box_max_world.array()).all()) {
      faces.push_back(face);
    }
  }
  return faces;
}

absl::StatusOr<std::vector<int>> ManualPolygon(const TriangleMesh& mesh, const ManualRoi3d& manual) {
  const std::vector<Eigen::Vector3d>& polygon = manual.polygon_world;
  const std::string name = ManualName(manual);
  if (polygon.size() < 3) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": a polygon needs at least 3 vertices, found ", polygon.size()));
  }
  if (!AllFinite(polygon)) return absl::InvalidArgumentError(absl::StrCat(name, ": polygon vertices must be finite"));
  if (!std::isfinite(manual.thickness_m) || manual.thickness_m <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": thickness_m must be a positive number of metres, got ", manual.thickness_m));
  }
  // Newell's normal: robust for any simple polygon, convex or not.
  Eigen::Vector3d normal = Eigen::Vector3d::Zero(), mean = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < polygon.size(); ++i) {
    normal += polygon[i].cross(polygon[(i + 1) % polygon.size()]);
    mean += polygon[i];
  }
  mean /= static_cast<double>(polygon.size());
  if (normal.norm() < 1e-12) return absl::InvalidArgumentError(absl::StrCat(name, ": the polygon has no area"));
  normal.normalize();
  const double half = 0.5 * manual.thickness_m;
  for (size_t i = 0; i < polygon.size(); ++i) {
    const double off = std::abs(normal.dot(polygon[i] - mean));
    if (off > half) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s: polygon vertex %d is %.3f m off the polygon's plane, more than half the thickness (%.3f m)", name, i,
          off, manual.thickness_m));
    }
  }
  const Eigen::Vector3d u = normal.unitOrthogonal(), v = normal.cross(u);
  std::vector<Eigen::Vector2d> polygon_2d;
  for (const Eigen::Vector3d& p : polygon) polygon_2d.emplace_back(u.dot(p - mean), v.dot(p - mean));
  std::vector<int> faces;
  for (int face = 0; face < static_cast<int>(mesh.faces.size()); ++face) {
    const Eigen::Vector3d d = FaceCentroid(mesh, face) - mean;
    if (std::abs(normal.dot(d)) <= half && PointInPolygon(polygon_2d, {u.dot(d), v.dot(d)})) faces.push_back(face);
  }
  return faces;
}

}  // namespace

Eigen::Vector3d FaceCentroid(const TriangleMesh& mesh, int face) {
  return (Corner(mesh, face, 0) + Corner(mesh, face, 1) + Corner(mesh, face, 2)) / 3.0;
}

std::vector<std::vector<int>> ConnectedComponents(const TriangleMesh& mesh, const std::vector<int>& faces) {
  std::vector<int> parent(faces.size());
  std::iota(parent.begin(), parent.end(), 0);
  absl::flat_hash_map<int, int> face_of_vertex;  // vertex -> the first listed face using it
  face_of_vertex.reserve(faces.size() * 2);
  for (int i = 0; i < static_cast<int>(faces.size()); ++i) {
    for (int k = 0; k < 3; ++k) {
      const auto [it, inserted] = face_of_vertex.try_emplace(mesh.faces[faces[i]][k], i);
      if (!inserted) parent[FindRoot(parent, i)] = FindRoot(parent, it->second);
    }
  }
  std::map<int, std::vector<int>> by_root;
  for (int i = 0; i < static_cast<int>(faces.size()); ++i) by_root[FindRoot(parent, i)].push_back(faces[i]);
  std::vector<std::vector<int>> components;
  components.reserve(by_root.size());
  for (auto& [root, members] : by_root) components.push_back(std::move(members));
  return components;
}

std::vector<Roi3d> SummarizeRois(const TriangleMesh& mesh, const std::vector<int>& face_roi) {
  std::map<int, std::vector<int>> faces_by_roi;
  for (int face = 0; face < static_cast<int>(face_roi.size()); ++face) {
    if (face_roi[face] >= 0) faces_by_roi[face_roi[face]].push_back(face);
  }
  std::vector<Roi3d> rois;
  for (const auto& [roi_id, faces] : faces_by_roi) {
    Roi3d roi;
    roi.roi_id = roi_id;
    const RoiComponent whole = Summarize(mesh, faces);
    roi.faces = whole.faces;
    roi.area_m2 = whole.area_m2;
    roi.centroid_world = whole.centroid_world;
    for (const std::vector<int>& component : ConnectedComponents(mesh, faces)) {
      roi.components.push_back(Summarize(mesh, component));
    }
    std::stable_sort(roi.components.begin(), roi.components.end(),
                     [](const RoiComponent& a, const RoiComponent& b) { return a.area_m2 > b.area_m2; });
    rois.push_back(std::move(roi));
  }
  return rois;
}

double FacesArea(const TriangleMesh& mesh, const std::vector<int>& faces) {
  double area = 0;
  for (const int face : faces) area += TriangleArea(mesh, face);
  return area;
}

absl::StatusOr<std::vector<int>> FacesOfManualRoi(const TriangleMesh& mesh, const ManualRoi3d& manual) {
  if (manual.roi_id <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(ManualName(manual), ": roi_id must be a positive ROI id, got ", manual.roi_id));
  }
  switch (manual.kind) {
    case ManualRoi3d::Kind::kFaces:
      return ManualFaceSet(mesh, manual);
    case ManualRoi3d::Kind::kBox:
      return ManualBox(mesh, manual);
    case ManualRoi3d::Kind::kPolygon:
      return ManualPolygon(mesh, manual);
  }
  return absl::InvalidArgumentError(absl::StrCat(ManualName(manual), ": unknown kind"));
}

bool PointInPolygon(const std::vector<Eigen::Vector2d>& polygon, const Eigen::Vector2d& point) {
  if (polygon.size() < 3) return false;
  bool inside = false;
  for (size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) {
    const Eigen::Vector2d& a = polygon[i];
    const Eigen::Vector2d& b = polygon[j];
    if ((a.y() > point.y()) != (b.y() > point.y()) &&
        point.x() < (b.x() - a.x()) * (point.y() - a.y()) / (b.y() - a.y()) + a.x()) {
      inside = !inside;
    }
  }
  return inside;
}

}  // namespace a3d::roi

// RemoveSmallComponents (declared in tsdf_volume.h): drops the floating fragments marching
// cubes leaves around noisy depth.

#include <algorithm>
#include <numeric>
#include <vector>

#include "core/fusion/tsdf_volume.h"

namespace a3d::fusion {
namespace {

class UnionFind {
 public:
  explicit UnionFind(size_t size) : parent_(size) { std::iota(parent_.begin(), parent_.end(), 0); }
  int Find(int i) {
    while (parent_[i] != i) i = parent_[i] = parent_[parent_[i]];  // path halving
    return i;
  }
  void Union(int a, int b) {
    a = Find(a);
    b = Find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

 private:
  std::vector<int> parent_;
};

bool FaceInRange(const Eigen::Vector3i& face, size_t num_vertices) {
  return (face.array() >= 0).all() && (face.array() < static_cast<int>(num_vertices)).all();
}

}  // namespace

TriangleMesh RemoveSmallComponents(const TriangleMesh& mesh, int min_faces) {
  const size_t num_vertices = mesh.vertices.size();
  // Faces sharing a vertex are connected: join the vertices of every face.
  UnionFind components(num_vertices);
  for (const Eigen::Vector3i& face : mesh.faces) {
    if (!FaceInRange(face, num_vertices)) continue;
    components.Union(face[0], face[1]);
    components.Union(face[0], face[2]);
  }
  std::vector<int> faces_of_component(num_vertices, 0);
  for (const Eigen::Vector3i& face : mesh.faces) {
    if (FaceInRange(face, num_vertices)) ++faces_of_component[components.Find(face[0])];
  }
  std::vector<char> keep_face(mesh.faces.size(), 0);
  std::vector<int> new_index(num_vertices, -1);
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const Eigen::Vector3i& face = mesh.faces[f];
    if (!FaceInRange(face, num_vertices) || faces_of_component[components.Find(face[0])] < min_faces) continue;
    keep_face[f] = 1;
    for (int corner = 0; corner < 3; ++corner) new_index[face[corner]] = 0;
  }
  // Kept vertices keep their order.
  TriangleMesh out;
  const bool colors = mesh.vertex_colors.size() == num_vertices;
  for (size_t v = 0; v < num_vertices; ++v) {
    if (new_index[v] < 0) continue;
    new_index[v] = static_cast<int>(out.vertices.size());
    out.vertices.push_back(mesh.vertices[v]);
    if (colors) out.vertex_colors.push_back(mesh.vertex_colors[v]);
  }
  const bool roi = mesh.face_roi.size() == mesh.faces.size();
  const bool visible = mesh.face_visible.size() == mesh.faces.size();
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    if (!keep_face[f]) continue;
    const Eigen::Vector3i& face = mesh.faces[f];
    out.faces.emplace_back(new_index[face[0]], new_index[face[1]], new_index[face[2]]);
    if (roi) out.face_roi.push_back(mesh.face_roi[f]);
    if (visible) out.face_visible.push_back(mesh.face_visible[f]);
  }
  return out;
}

}  // namespace a3d::fusion

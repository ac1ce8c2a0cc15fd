#pragma once
// Benchmark scenes of controlled size: a closed room (so every ray hits, as in the shop
// scene) with a square grid of boxes on its floor whose faces are subdivided, with
// per-vertex texture coordinates (each box side spans [0, 1]^2).

#include <vector>

#include <Eigen/Core>

#include "core/mesh/triangle_mesh.h"

namespace a3d::bench {

struct BoxGrid {
  TriangleMesh mesh;                  // p_world, z up, floor at z = 0
  std::vector<Eigen::Vector2f> uvs;   // one per vertex
  std::vector<int> face_box;          // box index per face, -1 for the room
};

// Appends an n x n grid of quads (two triangles each) spanning origin + [0,1] u + [0,1] v;
// counter-clockwise seen from the side u x v points to.
inline void AppendGridQuad(const Eigen::Vector3f& origin, const Eigen::Vector3f& u,
                           const Eigen::Vector3f& v, int n, int box, BoxGrid* grid) {
  const int first = static_cast<int>(grid->mesh.vertices.size());
  for (int j = 0; j <= n; ++j) {
    for (int i = 0; i <= n; ++i) {
      const float s = static_cast<float>(i) / n, t = static_cast<float>(j) / n;
      grid->mesh.vertices.push_back(origin + s * u + t * v);
      grid->uvs.emplace_back(s, 1 - t);
    }
  }
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const int a = first + j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
      grid->mesh.faces.emplace_back(a, b, d);
      grid->mesh.faces.emplace_back(a, d, c);
      grid->face_box.insert(grid->face_box.end(), 2, box);
    }
  }
}

// Six inward-facing sides of the box [lo, lo + size], each split into n x n quads.
inline void AppendRoom(const Eigen::Vector3f& lo, const Eigen::Vector3f& size, int n, BoxGrid* grid) {
  const Eigen::Vector3f x(size.x(), 0, 0), y(0, size.y(), 0), z(0, 0, size.z());
  AppendGridQuad(lo, x, y, n, -1, grid);              // floor (+z)
  AppendGridQuad(lo + z + y, x, -y, n, -1, grid);     // ceiling (-z)
  AppendGridQuad(lo, z, x, n, -1, grid);              // wall y = lo (+y)
  AppendGridQuad(lo + y + x, z, -x, n, -1, grid);     // wall y = hi (-y)
  AppendGridQuad(lo + y, z, -y, n, -1, grid);         // wall x = lo (+x)
  AppendGridQuad(lo + x, z, y, n, -1, grid);          // wall x = hi (-x)
}

// boxes_per_side^2 boxes of 0.3 m footprint on a 0.5 m pitch, heights 0.3-1.5 m, each side
// split into subdivisions^2 quads (12 * subdivisions^2 triangles per box), in a 3 m high
// room reaching 3 m beyond the grid.
inline BoxGrid MakeBoxGrid(int boxes_per_side, int subdivisions) {
  BoxGrid grid;
  const float extent = 0.5f * boxes_per_side + 6.0f;
  AppendRoom({-3, -3, 0}, {extent, extent, 3}, 8, &grid);
  for (int by = 0; by < boxes_per_side; ++by) {
    for (int bx = 0; bx < boxes_per_side; ++bx) {
      const int box = by * boxes_per_side + bx;
      const float h = 0.3f + 0.1f * static_cast<float>((box * 7) % 13);
      const Eigen::Vector3f o(0.5f * bx, 0.5f * by, 0);
      const Eigen::Vector3f x(0.3f, 0, 0), y(0, 0.3f, 0), z(0, 0, h);
      const int n = subdivisions;
      AppendGridQuad(o, x, z, n, box, &grid);               // front (normal -y)
      AppendGridQuad(o + x + y, -x, z, n, box, &grid);      // back (+y)
      AppendGridQuad(o + y, -y, z, n, box, &grid);          // left (-x)
      AppendGridQuad(o + x, y, z, n, box, &grid);           // right (+x)
      AppendGridQuad(o + z, x, y, n, box, &grid);           // top (+z)
      AppendGridQuad(o + y, x, -y, n, box, &grid);          // bottom (-z)
    }
  }
  return grid;
}

}  // namespace a3d::bench

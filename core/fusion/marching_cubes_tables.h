#pragma once
// Marching-cubes case tables (Lorensen & Cline 1987, in the form Paul Bourke published in
// "Polygonising a scalar field", public domain), internal to core/fusion.
//
// Corner c of a cube sits at kCornerOffset[c] (in voxels) from the cube's base voxel; bit c
// of the case index is set when corner c is inside the surface (tsdf < 0). Edge e joins
// corners kEdgeCorners[e][0] and kEdgeCorners[e][1]; the first is the lower end along the
// edge's axis kEdgeAxis[e] (0 = x, 1 = y, 2 = z), so the edge is "owned" by that corner's
// voxel, which is how vertices are shared between cubes.

#include <cstdint>

namespace a3d::fusion::internal {

inline constexpr int kCornerOffset[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                                            {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
inline constexpr int kEdgeCorners[12][2] = {{0, 1}, {1, 2}, {3, 2}, {0, 3}, {4, 5}, {5, 6},
                                            {7, 6}, {4, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
inline constexpr int kEdgeAxis[12] = {0, 1, 0, 1, 0, 1, 0, 1, 2, 2, 2, 2};

// The triangles of one case: edges (edges[3t], edges[3t+1], edges[3t+2]) of triangle t, in
// the order that makes the face counter-clockwise seen from outside (the positive side), so
// its normal (b - a) x (c - a) points towards positive TSDF.
struct CubeCase {
  int num_triangles = 0;
  int8_t edges[15] = {};
};

// case_index in [0, 256).
const CubeCase& CubeCaseFor(int case_index);

}  // namespace a3d::fusion::internal

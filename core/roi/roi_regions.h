#pragma once
// Mesh-only helpers of the ROI projection (roi_projection.h), shared with its tests.

#include <vector>

#include <Eigen/Core>

#include "core/mesh/triangle_mesh.h"

namespace a3d::roi {

// The mean of the face's three vertices, in double.
Eigen::Vector3d FaceCentroid(const TriangleMesh& mesh, int face);

// The faces of `faces` grouped into connected components (faces sharing a vertex; union-find),
// each component in the order of `faces`, components in order of their first face's root.
std::vector<std::vector<int>> ConnectedComponents(const TriangleMesh& mesh, const std::vector<int>& faces);

// Summed area of `faces` (m^2).
double FacesArea(const TriangleMesh& mesh, const std::vector<int>& faces);

}  // namespace a3d::roi

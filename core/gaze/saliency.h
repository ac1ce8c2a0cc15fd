#pragma once
// The saliency map (issue 7, map-gaze): fixation hits accumulated on the mesh with a
// Gaussian kernel over nearby surface, per participant or for a whole study (accumulate the
// hits of several recordings into one map), and its heat-map colours for a vertex-coloured
// PLY.
//
// "Nearby" is the Euclidean distance to the vertex, within `radius_sigmas` * sigma: on the
// locally flat surfaces of packages and shelves over a few centimetres it equals the surface
// distance. It does reach through a surface thinner than the radius (a 2 cm shelf board seen
// from above also warms its underside), which a geodesic kernel would avoid.

#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/mesh/triangle_mesh.h"

namespace a3d::gaze {

struct WeightedPoint {
  Eigen::Vector3d point_world = Eigen::Vector3d::Zero();
  double weight = 1;  // e.g. the fixation's duration in seconds
};

struct SaliencyOptions {
  double sigma_m = 0.03;      // the kernel's standard deviation, metres
  double radius_sigmas = 3;   // vertices farther than this many sigmas get nothing
};

// Per vertex of `mesh`: sum over the points of weight * exp(-d^2 / (2 sigma^2)).
// InvalidArgument for a non-positive sigma or radius, or a non-finite point or weight
// (named by index).
absl::StatusOr<std::vector<double>> AccumulateSaliency(const TriangleMesh& mesh, const std::vector<WeightedPoint>& points,
                                                       const SaliencyOptions& options);

// Heat-map colours, one per value: dark blue at 0 through cyan, green and yellow to red at
// the maximum (all dark blue when every value is 0). Values are scaled by the maximum.
std::vector<Eigen::Matrix<uint8_t, 3, 1>> HeatMapColours(const std::vector<double>& values);

}  // namespace a3d::gaze

#pragma once
// Areas and intersection-over-union of image polygons (pixels).

#include <vector>

#include <Eigen/Core>

namespace a3d {

using Polygon2d = std::vector<Eigen::Vector2d>;  // vertices in order, either orientation

// Shoelace area (absolute value) of a simple polygon; 0 for fewer than 3 vertices.
double PolygonArea(const Polygon2d& polygon);

// Area IoU of two simple polygons, in [0, 1]; 0 when either has no area. Exact for two
// convex polygons (cv::intersectConvexConvex) and 1 for identical vertex lists; otherwise
// both are rasterised together on a grid covering them with cells of 1/8 px (coarser for
// large polygons, at most ~4 Mpx), which is exact to about one cell along the boundary.
double PolygonIou(const Polygon2d& a, const Polygon2d& b);

}  // namespace a3d

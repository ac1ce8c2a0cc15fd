#include "core/gaze/saliency.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "absl/strings/str_cat.h"

namespace a3d::gaze {

namespace {

// Vertices bucketed in cubes of the kernel's radius: a point's vertices within the radius
// lie in its cube and the 26 around it.
class VertexGrid {
 public:
  VertexGrid(const std::vector<Eigen::Vector3f>& vertices, double cell_m) : cell_m_(cell_m) {
    for (int i = 0; i < static_cast<int>(vertices.size()); ++i) cells_[Key(vertices[i].cast<double>())].push_back(i);
  }
  template <typename Fn>
  void ForEachNear(const Eigen::Vector3d& p, Fn fn) const {
    const Eigen::Vector3i c = Cell(p);
    for (int dz = -1; dz <= 1; ++dz) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          auto it = cells_.find(Pack(c + Eigen::Vector3i(dx, dy, dz)));
          if (it == cells_.end()) continue;
          for (int index : it->second) fn(index);
        }
      }
    }
  }

 private:
  Eigen::Vector3i Cell(const Eigen::Vector3d& p) const { return (p / cell_m_).array().floor().cast<int>(); }
  static int64_t Pack(const Eigen::Vector3i& c) {
    return (static_cast<int64_t>(c.x() & 0x1FFFFF) << 42) | (static_cast<int64_t>(c.y() & 0x1FFFFF) << 21) |
           static_cast<int64_t>(c.z() & 0x1FFFFF);
  }
  int64_t Key(const Eigen::Vector3d& p) const { return Pack(Cell(p)); }

  double cell_m_;
  std::unordered_map<int64_t, std::vector<int>> cells_;
};

}  // namespace

absl::StatusOr<std::vector<double>> AccumulateSaliency(const TriangleMesh& mesh, const std::vector<WeightedPoint>& points,
                                                       const SaliencyOptions& options) {
  if (!(options.sigma_m > 0) || !(options.radius_sigmas > 0)) {
    return absl::InvalidArgumentError(absl::StrCat("saliency: sigma_m (", options.sigma_m, ") and radius_sigmas (",
                                                   options.radius_sigmas, ") must be positive"));
  }
  for (size_t i = 0; i < points.size(); ++i) {
    if (!points[i].point_world.allFinite() || !std::isfinite(points[i].weight)) {
      return absl::InvalidArgumentError(absl::StrCat("saliency: point ", i, " has a non-finite position or weight"));
    }
  }
  const double radius_m = options.sigma_m * options.radius_sigmas;
  const double inverse_two_sigma_sq = 1.0 / (2.0 * options.sigma_m * options.sigma_m);
  const VertexGrid grid(mesh.vertices, radius_m);
  std::vector<double> saliency(mesh.vertices.size(), 0.0);
  for (const WeightedPoint& point : points) {
    grid.ForEachNear(point.point_world, [&](int vertex) {
      const double d_sq = (mesh.vertices[vertex].cast<double>() - point.point_world).squaredNorm();
      if (d_sq <= radius_m * radius_m) saliency[vertex] += point.weight * std::exp(-d_sq * inverse_two_sigma_sq);
    });
  }
  return saliency;
}

std::vector<Eigen::Matrix<uint8_t, 3, 1>> HeatMapColours(const std::vector<double>& values) {
  const double maximum = values.empty() ? 0.0 : *std::max_element(values.begin(), values.end());
  // Dark blue, blue, cyan, green, yellow, red at 0, 0.2, ..., 1.
  static const Eigen::Vector3d kStops[] = {{0, 0, 96}, {0, 0, 255}, {0, 255, 255}, {0, 255, 0}, {255, 255, 0}, {255, 0, 0}};
  std::vector<Eigen::Matrix<uint8_t, 3, 1>> colours;
  colours.reserve(values.size());
  for (double value : values) {
    const double t = maximum > 0 ? std::clamp(value / maximum, 0.0, 1.0) : 0.0;
    const double position = t * 5.0;
    const int stop = std::min(4, static_cast<int>(position));
    const Eigen::Vector3d rgb = kStops[stop] + (position - stop) * (kStops[stop + 1] - kStops[stop]);
    colours.push_back(rgb.array().round().cast<uint8_t>().matrix());
  }
  return colours;
}

}  // namespace a3d::gaze

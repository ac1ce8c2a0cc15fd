#include "core/localization/guided_matching.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>

namespace a3d::localization {
namespace {

// The frame's keypoints bucketed in square cells of the search radius, so a window needs
// only the 3x3 cells around its centre.
class KeypointGrid {
 public:
  KeypointGrid(const std::vector<features::Keypoint>& keypoints, int width, int height, double cell_px)
      : cell_px_(cell_px),
        cols_(std::max(1, static_cast<int>(std::ceil(width / cell_px)))),
        rows_(std::max(1, static_cast<int>(std::ceil(height / cell_px)))),
        cells_(static_cast<size_t>(cols_) * rows_) {
    for (int k = 0; k < static_cast<int>(keypoints.size()); ++k) {
      const auto [col, row] = CellOf(keypoints[k].pixel.cast<double>());
      cells_[static_cast<size_t>(row) * cols_ + col].push_back(k);
    }
  }

  // Calls visit(k) for every keypoint in the cells around `pixel` (a superset of the window).
  template <typename Visit>
  void ForEachNear(const Eigen::Vector2d& pixel, Visit visit) const {
    const auto [col, row] = CellOf(pixel);
    for (int r = std::max(0, row - 1); r <= std::min(rows_ - 1, row + 1); ++r) {
      for (int c = std::max(0, col - 1); c <= std::min(cols_ - 1, col + 1); ++c) {
        for (int k : cells_[static_cast<size_t>(r) * cols_ + c]) visit(k);
      }
    }
  }

 private:
  std::pair<int, int> CellOf(const Eigen::Vector2d& pixel) const {
    return {std::clamp(static_cast<int>(std::floor(pixel.x() / cell_px_)), 0, cols_ - 1),
            std::clamp(static_cast<int>(std::floor(pixel.y() / cell_px_)), 0, rows_ - 1)};
  }

  double cell_px_;
  int cols_;
  int rows_;
  std::vector<std::vector<int>> cells_;
};

int64_t DistanceSquared(const features::Descriptors& a, Eigen::Index row_a, const features::Descriptors& b,
                        Eigen::Index row_b) {
  return (a.row(row_a).cast<int>() - b.row(row_b).cast<int>()).squaredNorm();
}

}  // namespace

std::vector<GuidedMatch> MatchAroundPose(const features::FrameFeatures& frame, const Camera& camera,
                                         const Rigid3d& world_from_camera_prior,
                                         const std::vector<Eigen::Vector3d>& points_world,
                                         const features::Descriptors& point_descriptors,
                                         const GuidedMatchOptions& options) {
  constexpr int64_t kNone = std::numeric_limits<int64_t>::max();
  const KeypointGrid grid(frame.keypoints, camera.width, camera.height, options.radius_px);
  const double radius_sq = options.radius_px * options.radius_px;
  const double ratio_sq = options.ratio * options.ratio;
  const auto max_distance_sq = static_cast<int64_t>(options.max_distance * options.max_distance);
  const Rigid3d camera_from_world = world_from_camera_prior.Inverse();
  // Per keypoint, the point that claims it with the nearest descriptor.
  std::vector<std::pair<int64_t, int>> claim(frame.keypoints.size(), {kNone, -1});
  for (int p = 0; p < static_cast<int>(points_world.size()); ++p) {
    const Eigen::Vector3d point_camera = camera_from_world * points_world[p];
    if (point_camera.z() < options.min_depth_m) continue;
    const std::optional<Eigen::Vector2d> pixel = camera.Project(point_camera);
    if (!pixel || !camera.IsInImage(*pixel)) continue;
    int best = -1;
    int64_t best_sq = kNone, second_sq = kNone;
    grid.ForEachNear(*pixel, [&](int k) {
      if ((frame.keypoints[k].pixel.cast<double>() - *pixel).squaredNorm() > radius_sq) return;
      const int64_t distance_sq = DistanceSquared(frame.descriptors, k, point_descriptors, p);
      if (distance_sq < best_sq) {
        second_sq = best_sq;
        best_sq = distance_sq;
        best = k;
      } else if (distance_sq < second_sq) {
        second_sq = distance_sq;
      }
    });
    if (best < 0 || best_sq > max_distance_sq) continue;
    if (second_sq != kNone && static_cast<double>(best_sq) >= ratio_sq * static_cast<double>(second_sq)) continue;
    if (best_sq < claim[best].first) claim[best] = {best_sq, p};
  }
  std::vector<GuidedMatch> matches;
  for (int k = 0; k < static_cast<int>(claim.size()); ++k) {
    if (claim[k].second >= 0) matches.push_back({k, claim[k].second, std::sqrt(static_cast<double>(claim[k].first))});
  }
  return matches;
}

}  // namespace a3d::localization

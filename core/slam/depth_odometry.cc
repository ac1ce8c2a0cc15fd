#include "core/slam/depth_odometry.h"

#include <cmath>
#include <optional>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

namespace a3d::slam {
namespace {

// The 3D point of a pixel of a depth image, in its camera frame; nullopt without depth.
std::optional<Eigen::Vector3d> PointAt(const features::DepthImage& depth, const Camera& camera, int x, int y) {
  if (x < 0 || y < 0 || x >= depth.width || y >= depth.height) return std::nullopt;
  const float z = depth.at(x, y);
  if (!(z > 0)) return std::nullopt;
  return camera.Unproject(Eigen::Vector2d(x, y), z);
}

// Unit normal from the neighbours `step` pixels away, pointing toward the camera.
std::optional<Eigen::Vector3d> NormalAt(const features::DepthImage& depth, const Camera& camera, int x, int y,
                                        int step) {
  const auto centre = PointAt(depth, camera, x, y);
  const auto right = PointAt(depth, camera, x + step, y), left = PointAt(depth, camera, x - step, y);
  const auto down = PointAt(depth, camera, x, y + step), up = PointAt(depth, camera, x, y - step);
  if (!centre || !right || !left || !down || !up) return std::nullopt;
  // A depth jump inside the stencil is an occlusion edge, not a surface.
  const double limit = 0.05 * centre->z();
  for (const Eigen::Vector3d* p : {&*right, &*left, &*down, &*up}) {
    if (std::abs(p->z() - centre->z()) > limit) return std::nullopt;
  }
  Eigen::Vector3d normal = (*right - *left).cross(*down - *up);
  if (normal.norm() < 1e-12) return std::nullopt;
  normal.normalize();
  if (normal.dot(*centre) > 0) normal = -normal;
  return normal;
}

}  // namespace

DepthOdometryResult AlignDepth(const features::DepthImage& previous, const features::DepthImage& current,
                               const Camera& camera, const Rigid3d& predicted_previous_from_current,
                               const DepthOdometryOptions& options) {
  DepthOdometryResult result;
  if (previous.width != current.width || previous.height != current.height || previous.width != camera.width) {
    return result;
  }
  std::vector<Eigen::Vector3d> points_current;
  for (int y = 0; y < current.height; y += options.point_step_px) {
    for (int x = 0; x < current.width; x += options.point_step_px) {
      if (auto p = PointAt(current, camera, x, y)) points_current.push_back(*p);
    }
  }
  result.points = static_cast<int>(points_current.size());
  if (result.points < options.min_inliers) return result;

  Rigid3d previous_from_current = predicted_previous_from_current;
  // [w, v] of the estimate relative to the prediction, summed over the small updates.
  Eigen::Matrix<double, 6, 1> deviation_from_prediction = Eigen::Matrix<double, 6, 1>::Zero();
  for (int iteration = 0; iteration < options.max_iterations; ++iteration) {
    Eigen::Matrix<double, 6, 6> normal_matrix = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix3d normal_spread = Eigen::Matrix3d::Zero();
    Eigen::Matrix<double, 6, 1> rhs = Eigen::Matrix<double, 6, 1>::Zero();
    int inliers = 0;
    double squared_sum = 0;
    for (const Eigen::Vector3d& p_current : points_current) {
      const Eigen::Vector3d p = previous_from_current * p_current;
      const std::optional<Eigen::Vector2d> pixel = camera.Project(p);
      if (!pixel || p.z() <= 0) continue;
      const int x = static_cast<int>(std::lround(pixel->x())), y = static_cast<int>(std::lround(pixel->y()));
      const auto q = PointAt(previous, camera, x, y);
      if (!q || (*q - p).norm() > options.max_distance_m) continue;
      const auto n = NormalAt(previous, camera, x, y, options.normal_step_px);
      if (!n) continue;
      // Residual n . (p - q) for a small motion [w, v] applied on the left: p' = p + w x p + v.
      const double residual = n->dot(p - *q);
      Eigen::Matrix<double, 6, 1> jacobian;
      jacobian.head<3>() = p.cross(*n);
      jacobian.tail<3>() = *n;
      normal_matrix += jacobian * jacobian.transpose();
      normal_spread += *n * n->transpose();
      rhs -= jacobian * residual;
      squared_sum += residual * residual;
      ++inliers;
    }
    result.inliers = inliers;
    if (inliers < options.min_inliers) return result;
    result.rms_m = std::sqrt(squared_sum / inliers);
    // Surfaces facing fewer than three directions (one wall, a wall and the floor) leave a
    // translation the depth cannot see; the damping would fill it in from the prediction,
    // which is a guess, so such a view does not count as tracked.
    result.normal_spread = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(normal_spread / inliers).eigenvalues()(0);
    // The prior keeps directions the geometry leaves free near the prediction: a quadratic
    // pull of the whole deviation from it (not only of this step, which would let the pose
    // slide a little further every iteration), scaled to the data (trace / 6).
    const double prior = options.prior_weight * normal_matrix.trace() / 6.0;
    normal_matrix.diagonal().array() += prior;
    rhs -= prior * deviation_from_prediction;
    const Eigen::Matrix<double, 6, 1> delta = normal_matrix.ldlt().solve(rhs);
    if (!delta.allFinite()) return result;
    deviation_from_prediction += delta;
    const Eigen::Vector3d w = delta.head<3>(), v = delta.tail<3>();
    const double angle = w.norm();
    const Eigen::Quaterniond dq = angle > 1e-12 ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, w / angle))
                                                : Eigen::Quaterniond::Identity();
    previous_from_current = Rigid3d(dq, v) * previous_from_current;
    if (angle < 1e-5 && v.norm() < 1e-5) break;
  }
  result.previous_from_current = previous_from_current;
  result.ok = result.inliers >= options.min_inlier_fraction * result.points &&
              result.normal_spread >= options.min_normal_spread;
  return result;
}

}  // namespace a3d::slam

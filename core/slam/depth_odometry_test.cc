#include "core/slam/depth_odometry.h"

#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Geometry>

#include "gtest/gtest.h"

namespace a3d::slam {
namespace {

constexpr double kDegToRad = M_PI / 180;

struct Plane {
  Eigen::Vector3d normal;  // n . p = offset_m, in the previous camera's frame
  double offset_m;
};

// The depth a camera at `previous_from_current` sees of `planes` (the nearest one per pixel).
features::DepthImage RenderDepth(const Camera& camera, const std::vector<Plane>& planes,
                                 const Rigid3d& previous_from_current) {
  features::DepthImage depth{camera.width, camera.height, std::vector<float>(camera.width * camera.height, 0.f)};
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      const Eigen::Vector3d ray_current((x - camera.cx) / camera.fx, (y - camera.cy) / camera.fy, 1.0);
      const Eigen::Vector3d origin = previous_from_current.translation;
      const Eigen::Vector3d ray = previous_from_current.rotation * ray_current;
      double nearest = std::numeric_limits<double>::infinity();
      for (const Plane& plane : planes) {
        const double along = plane.normal.dot(ray);
        if (std::abs(along) < 1e-9) continue;
        const double t = (plane.offset_m - plane.normal.dot(origin)) / along;
        if (t > 0.1 && t < nearest) nearest = t;
      }
      // t is the depth: the ray's z in the current camera is 1.
      if (nearest < 6) depth.depth_m[static_cast<size_t>(y) * camera.width + x] = static_cast<float>(nearest);
    }
  }
  return depth;
}

Camera SmallCamera() { return Camera::Pinhole(160, 120, 120, 120, 79.5, 59.5); }

// Three walls seen from inside, each at 30-40 degrees to the view: a left, a right and a
// lower one (walls seen at a grazing angle fail the normals' depth-jump check on so small
// an image).
std::vector<Plane> Corner() {
  return {{Eigen::Vector3d(0.7, 0, 1).normalized(), 1.2},
          {Eigen::Vector3d(-0.7, 0, 1).normalized(), 1.2},
          {Eigen::Vector3d(0, -0.7, 1).normalized(), 1.0}};
}

TEST(AlignDepth, RecoversTheMotionInACorner) {
  const Camera camera = SmallCamera();
  const Rigid3d truth(Eigen::Quaterniond(Eigen::AngleAxisd(1.5 * kDegToRad, Eigen::Vector3d(0.2, 1, 0.1).normalized())),
                      Eigen::Vector3d(0.02, -0.01, 0.03));
  const features::DepthImage previous = RenderDepth(camera, Corner(), Rigid3d::Identity());
  const features::DepthImage current = RenderDepth(camera, Corner(), truth);
  DepthOdometryOptions options;
  options.point_step_px = 3;
  options.min_inliers = 200;
  const DepthOdometryResult result = AlignDepth(previous, current, camera, Rigid3d::Identity(), options);
  ASSERT_TRUE(result.ok) << "inliers " << result.inliers << " of " << result.points << ", spread " << result.normal_spread;
  EXPECT_LT(TranslationDistance(result.previous_from_current, truth), 0.003);
  EXPECT_LT(RotationDistanceDeg(result.previous_from_current, truth), 0.1);
}

// Facing one wall, a slide along it changes no depth: the alignment fails, and the directions
// the wall leaves free stay at the prediction instead of wandering.
TEST(AlignDepth, ABareWallFailsAndKeepsThePredictionAlongIt) {
  const Camera camera = SmallCamera();
  const std::vector<Plane> wall = {{Eigen::Vector3d(0, 0, 1), 2.0}};
  const Rigid3d truth(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.05, 0, 0.01));
  const Rigid3d predicted(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.01, 0, 0));
  DepthOdometryOptions options;
  options.point_step_px = 3;
  options.min_inliers = 200;
  const DepthOdometryResult result = AlignDepth(RenderDepth(camera, wall, Rigid3d::Identity()),
                                                RenderDepth(camera, wall, truth), camera, predicted, options);
  EXPECT_FALSE(result.ok);
  EXPECT_GT(result.inliers, 1000);
  EXPECT_LT(result.normal_spread, options.min_normal_spread);
  // Depth along the wall's normal is measured; the slide along it is the prediction's.
  EXPECT_NEAR(result.previous_from_current.translation.z(), 0.01, 0.002);
  EXPECT_NEAR(result.previous_from_current.translation.x(), 0.01, 0.002);
}

}  // namespace
}  // namespace a3d::slam

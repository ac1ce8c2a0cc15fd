#include "core/camera/camera.h"

#include <random>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "gtest/gtest.h"

namespace a3d {
namespace {

// Pupil Labs Neon scene camera from ../shared/data/etg/neon_demo/calibration.bin: a wide
// lens with OpenCV's 8-coefficient rational model.
Camera NeonSceneCamera() {
  Camera camera = Camera::Pinhole(1600, 1200, 888.4111, 888.3595, 805.0976, 618.6383);
  camera.model = CameraModelType::kOpenCvRadTan;
  camera.distortion = {-0.13019, 0.10850, 7.663e-05, -1.986e-04,
                       3.540e-05, 0.16973, 0.05219, 0.02493};
  return camera;
}

Camera WideFisheye() {
  Camera camera = Camera::Pinhole(1280, 960, 420.0, 421.0, 640.5, 479.5);
  camera.model = CameraModelType::kOpenCvFisheye;
  camera.distortion = {0.05, -0.01, 0.002, -0.0005};
  return camera;
}

std::vector<Eigen::Vector3d> RandomPointsInFront(int count, double max_angle_rad, int seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> angle(0, max_angle_rad), azimuth(-M_PI, M_PI),
      depth(0.5, 8.0);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < count; ++i) {
    const double theta = angle(rng), phi = azimuth(rng), d = depth(rng);
    points.emplace_back(d * std::sin(theta) * std::cos(phi), d * std::sin(theta) * std::sin(phi),
                        d * std::cos(theta));
  }
  return points;
}

cv::Mat CameraMatrix(const Camera& camera) {
  return (cv::Mat_<double>(3, 3) << camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
}

TEST(Camera, PinholeKnownValues) {
  const Camera camera = Camera::Pinhole(640, 480, 525, 525, 319.5, 239.5);
  ASSERT_TRUE(camera.Validate().ok());
  EXPECT_TRUE(camera.Project({0, 0, 2})->isApprox(Eigen::Vector2d(319.5, 239.5)));
  // 1 m right at 2 m depth -> 525 * 0.5 px right of centre.
  EXPECT_NEAR(camera.Project({1, 0, 2})->x(), 319.5 + 262.5, 1e-12);
  EXPECT_FALSE(camera.Project({0, 0, -1}).has_value());
  const Eigen::Vector3d p = *camera.Unproject({100, 50}, 3.0);
  EXPECT_NEAR(p.z(), 3.0, 1e-12);
  EXPECT_NEAR(camera.Project(p)->x(), 100, 1e-9);
}

TEST(Camera, IclNegativeFocalLengthIsValidAndRoundTrips) {
  const Camera camera = Camera::Pinhole(640, 480, 481.2, -480.0, 319.5, 239.5);
  ASSERT_TRUE(camera.Validate().ok());
  const Eigen::Vector3d ray = *camera.PixelToRay({10, 20});
  EXPECT_NEAR(camera.Project(ray * 4)->y(), 20, 1e-9);
  EXPECT_GT(ray.y(), 0);  // fy < 0 flips the y axis: top rows look up-positive
}

TEST(Camera, RadTanMatchesOpenCvProjectPoints) {
  for (int n : {4, 5, 8}) {
    Camera camera = NeonSceneCamera();
    camera.distortion.resize(n);
    const auto points = RandomPointsInFront(200, 0.9, n);
    std::vector<cv::Point3d> cv_points;
    for (const auto& p : points) cv_points.emplace_back(p.x(), p.y(), p.z());
    std::vector<cv::Point2d> expected;
    cv::projectPoints(cv_points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), CameraMatrix(camera),
                      camera.distortion, expected);
    for (size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector2d pixel = *camera.Project(points[i]);
      EXPECT_NEAR(pixel.x(), expected[i].x, 1e-6) << "coefficients " << n;
      EXPECT_NEAR(pixel.y(), expected[i].y, 1e-6) << "coefficients " << n;
    }
  }
}

TEST(Camera, FisheyeMatchesOpenCvFisheyeProjectPoints) {
  const Camera camera = WideFisheye();
  const auto points = RandomPointsInFront(200, 1.2, 7);  // up to ~69 degrees off axis
  std::vector<cv::Point3d> cv_points;
  for (const auto& p : points) cv_points.emplace_back(p.x(), p.y(), p.z());
  std::vector<cv::Point2d> expected;
  cv::fisheye::projectPoints(cv_points, expected, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0),
                             CameraMatrix(camera), camera.distortion);
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector2d pixel = *camera.Project(points[i]);
    EXPECT_NEAR(pixel.x(), expected[i].x, 1e-6);
    EXPECT_NEAR(pixel.y(), expected[i].y, 1e-6);
  }
}

TEST(Camera, PixelToRayRoundTripsForEveryModel) {
  for (const Camera& camera :
       {Camera::Pinhole(640, 480, 525, 525, 319.5, 239.5), NeonSceneCamera(), WideFisheye()}) {
    // The inner 80 % of the image: the Neon calibration's distortion curve peaks at a
    // distorted radius of ~1.08, short of its own image corners (see the next test).
    for (int y = camera.height / 10; y <= camera.height * 9 / 10; y += camera.height / 10) {
      for (int x = camera.width / 10; x <= camera.width * 9 / 10; x += camera.width / 10) {
        const Eigen::Vector2d pixel(x, y);
        const auto ray = camera.PixelToRay(pixel);
        ASSERT_TRUE(ray.has_value()) << CameraModelName(camera.model) << " " << x << "," << y;
        EXPECT_NEAR(ray->norm(), 1.0, 1e-12);
        const auto back = camera.Project(*ray * 2.5);
        ASSERT_TRUE(back.has_value());
        EXPECT_LT((*back - pixel).norm(), 1e-6) << CameraModelName(camera.model);
      }
    }
  }
}

TEST(Camera, PixelsBeyondTheDistortionFoldHaveNoRay) {
  // For this calibration r_d(r) rises to ~1.08 at r ~ 2.3 and falls after: the image corner
  // (r_d ~ 1.14) is imaged by no ray, and a folded-back solution must not be returned.
  EXPECT_FALSE(NeonSceneCamera().PixelToRay({0, 0}).has_value());
}

TEST(Camera, FisheyeImagesPointsBeyondNinetyDegrees) {
  const Camera camera = WideFisheye();
  const Eigen::Vector3d behind_side(1.0, 0.0, -0.2);  // ~101 degrees off axis
  const auto pixel = camera.Project(behind_side);
  ASSERT_TRUE(pixel.has_value());
  const auto ray = camera.PixelToRay(*pixel);
  ASSERT_TRUE(ray.has_value());
  EXPECT_LT((*ray - behind_side.normalized()).norm(), 1e-6);
}

TEST(Camera, UndistortionMatchesOpenCvUndistortPoints) {
  const Camera camera = NeonSceneCamera();
  std::vector<cv::Point2d> pixels{{100, 100}, {800, 600}, {1500, 1100}, {20, 1180}};
  std::vector<cv::Point2d> normalized;
  cv::undistortPoints(pixels, normalized, CameraMatrix(camera), camera.distortion, cv::noArray(),
                      cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-14));
  for (size_t i = 0; i < pixels.size(); ++i) {
    const Eigen::Vector3d ray = *camera.PixelToRay({pixels[i].x, pixels[i].y});
    EXPECT_NEAR(ray.x() / ray.z(), normalized[i].x, 1e-6);
    EXPECT_NEAR(ray.y() / ray.z(), normalized[i].y, 1e-6);
  }
}

TEST(Camera, ValidateRejectsBadParameters) {
  Camera camera = NeonSceneCamera();
  camera.distortion.resize(6);
  EXPECT_FALSE(camera.Validate().ok());
  Camera zero_focal = Camera::Pinhole(640, 480, 0, 525, 320, 240);
  EXPECT_FALSE(zero_focal.Validate().ok());
  Camera no_size = Camera::Pinhole(0, 480, 525, 525, 320, 240);
  EXPECT_FALSE(no_size.Validate().ok());
  Camera fisheye = WideFisheye();
  fisheye.distortion.pop_back();
  EXPECT_FALSE(fisheye.Validate().ok());
  EXPECT_FALSE(ParseCameraModelName("kb8").ok());
  EXPECT_EQ(*ParseCameraModelName("opencv_fisheye"), CameraModelType::kOpenCvFisheye);
}

TEST(Camera, ScaledKeepsRaysThroughCorrespondingPixels) {
  const Camera camera = Camera::Pinhole(1280, 960, 1000, 1000, 639.5, 479.5);
  const Camera half = camera.Scaled(640, 480);
  EXPECT_DOUBLE_EQ(half.fx, 500);
  EXPECT_DOUBLE_EQ(half.cx, 319.5);
  const Eigen::Vector3d p(0.3, -0.1, 2);
  EXPECT_LT((*half.Project(p) - (*camera.Project(p) + Eigen::Vector2d(0.5, 0.5)) / 2 +
             Eigen::Vector2d(0.5, 0.5)).norm(), 1e-9);
}

}  // namespace
}  // namespace a3d

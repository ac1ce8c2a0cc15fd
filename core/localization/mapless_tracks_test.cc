#include "core/localization/mapless_tracks.h"

#include <algorithm>
#include <random>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "core/slam/optimization.h"
#include "core/slam/pnp.h"
#include "gtest/gtest.h"

namespace a3d::localization {
namespace {

constexpr double kPlaneZ = 3.0;  // a textured wall 3 m in front of the start
constexpr double kTexelM = 0.004;

// Seeded blobs of random grey levels, smoothed: texture corners can be found in and flow can follow.
cv::Mat WallTexture() {
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> grey(0, 255);
  cv::Mat coarse(150, 200, CV_8UC1);
  for (int r = 0; r < coarse.rows; ++r) {
    for (int c = 0; c < coarse.cols; ++c) coarse.at<uint8_t>(r, c) = static_cast<uint8_t>(grey(rng));
  }
  cv::Mat texture;
  cv::resize(coarse, texture, cv::Size(2000, 1500), 0, 0, cv::INTER_LINEAR);
  cv::GaussianBlur(texture, texture, cv::Size(0, 0), 2.0);
  return texture;
}

// The wall z = kPlaneZ (texture centred on the origin) seen by `camera` from `world_from_camera`.
cv::Mat Render(const cv::Mat& texture, const Camera& camera, const Rigid3d& world_from_camera) {
  cv::Mat map_x(camera.height, camera.width, CV_32FC1), map_y(camera.height, camera.width, CV_32FC1);
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector3d ray = world_from_camera.rotation * *camera.PixelToRay(Eigen::Vector2d(u, v));
      const double s = (kPlaneZ - world_from_camera.translation.z()) / ray.z();
      const Eigen::Vector3d p = world_from_camera.translation + s * ray;
      map_x.at<float>(v, u) = static_cast<float>(p.x() / kTexelM + texture.cols / 2.0);
      map_y.at<float>(v, u) = static_cast<float>(p.y() / kTexelM + texture.rows / 2.0);
    }
  }
  cv::Mat image;
  cv::remap(texture, image, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(128));
  return image;
}

// Walking sideways past the wall at 2 cm per frame while turning 0.1 deg per frame.
Rigid3d PoseAt(int frame) {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * frame * M_PI / 180, Eigen::Vector3d::UnitY())),
                 Eigen::Vector3d(0.02 * frame, 0.005 * frame, 0));
}

std::vector<cv::Mat> Pyramid(const cv::Mat& image) {
  std::vector<cv::Mat> pyramid;
  cv::buildOpticalFlowPyramid(image, pyramid, cv::Size(21, 21), 3);
  return pyramid;
}

// The bridge's pose as the localizer finds it: PnP RANSAC on the triangulated corners at
// their tracked pixels, then refinement on the inliers.
std::optional<Rigid3d> PoseFromTracks(const MaplessTracks& tracks, const Camera& camera) {
  std::vector<Eigen::Vector3d> points_world;
  std::vector<slam::PointObservation> observations;
  for (const MaplessPoint& point : tracks.Triangulated()) {
    const Eigen::Vector3d ray = *camera.PixelToRay(point.pixel);
    slam::PointObservation observation;
    observation.normalized = ray.head<2>() / ray.z();
    points_world.push_back(point.point_world);
    observations.push_back(observation);
  }
  const std::optional<slam::PnpEstimate> estimate = slam::PnpRansac(points_world, observations, camera.fx, 2, 30, 300);
  if (!estimate) return std::nullopt;
  slam::PoseRefinementOptions refinement;
  refinement.residuals.focal_px = camera.fx;
  refinement.residuals.use_depth = false;
  const absl::StatusOr<slam::PoseRefinementResult> refined =
      slam::RefinePose(points_world, observations, estimate->world_from_camera, refinement, estimate->inlier);
  if (!refined.ok()) return std::nullopt;
  return refined->world_from_camera;
}

// The wall seen from the first pose, its corners detected there.
class MaplessTracksTest : public ::testing::Test {
 protected:
  void SetUp() override {
    image = Render(texture, camera, PoseAt(0));
    previous = Pyramid(image);
    tracks.Update(image, PoseAt(0), {});
  }

  const Camera camera = Camera::Pinhole(640, 480, 500, 500, 319.5, 239.5);
  const cv::Mat texture = WallTexture();
  MaplessTracks tracks{camera, MaplessTrackOptions{}};
  cv::Mat image;
  std::vector<cv::Mat> previous;
};

TEST_F(MaplessTracksTest, TriangulatesTheWallFromKnownPoses) {
  ASSERT_GT(tracks.size(), 100) << "no corners found in the textured wall";
  EXPECT_TRUE(tracks.Triangulated().empty()) << "one view cannot triangulate anything";
  for (int frame = 1; frame <= 30; ++frame) {
    image = Render(texture, camera, PoseAt(frame));
    std::vector<cv::Mat> pyramid = Pyramid(image);
    tracks.Flow(previous, pyramid, PoseAt(frame));
    tracks.Update(image, PoseAt(frame), {});
    previous = std::move(pyramid);
  }
  const std::vector<MaplessPoint> points = tracks.Triangulated();
  ASSERT_GE(points.size(), 60u);
  std::vector<double> depth_error_m;
  for (const MaplessPoint& point : points) depth_error_m.push_back(std::abs(point.point_world.z() - kPlaneZ));
  std::sort(depth_error_m.begin(), depth_error_m.end());
  EXPECT_LT(depth_error_m[depth_error_m.size() / 2], 0.01) << "median distance from the wall";
  EXPECT_LT(depth_error_m[depth_error_m.size() * 9 / 10], 0.04) << "90th percentile distance from the wall";
}

// The bridge itself: known poses for 30 frames (the model's landmarks tracked), then 20
// frames localized on the triangulated corners alone, each pose feeding the next
// triangulations. The drift after 20 frames (40 cm walked) stays within 2 cm.
TEST_F(MaplessTracksTest, CarriesThePoseOnWithoutTheModel) {
  Rigid3d pose = PoseAt(0), velocity;
  for (int frame = 1; frame <= 50; ++frame) {
    image = Render(texture, camera, PoseAt(frame));
    std::vector<cv::Mat> pyramid = Pyramid(image);
    tracks.Flow(previous, pyramid, pose * velocity);
    Rigid3d next = PoseAt(frame);
    if (frame > 30) {
      const std::optional<Rigid3d> bridged = PoseFromTracks(tracks, camera);
      ASSERT_TRUE(bridged.has_value()) << "the bridge lost the pose at frame " << frame;
      next = *bridged;
    }
    velocity = pose.Inverse() * next;
    pose = next;
    tracks.Update(image, pose, {});
    previous = std::move(pyramid);
  }
  EXPECT_LT(TranslationDistance(pose, PoseAt(50)), 0.02);
  EXPECT_LT(RotationDistanceDeg(pose, PoseAt(50)), 0.5);
}

TEST_F(MaplessTracksTest, ABlankFrameLosesEveryTrack) {
  ASSERT_GT(tracks.size(), 0);
  const cv::Mat blank(image.size(), CV_8UC1, cv::Scalar(200));
  tracks.Update(blank, PoseAt(1), {});  // nothing to add in a blank frame
  const int before = tracks.size();
  tracks.Flow(previous, Pyramid(blank), PoseAt(1));
  EXPECT_LT(tracks.size(), before / 4) << "flow into a frame without texture must not keep the tracks";
}

}  // namespace
}  // namespace a3d::localization

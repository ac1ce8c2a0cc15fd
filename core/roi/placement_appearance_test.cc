#include "core/roi/placement_appearance.h"

#include <random>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "core/roi/test_textures.h"
#include "gtest/gtest.h"

namespace a3d::roi {
namespace {

features::GrayImage Texture(int width, int height, uint32_t seed) {
  return testing::BlurredBlobs(width, height, seed, 3.0);
}

cv::Mat Homography(const Eigen::Matrix3d& h) {
  cv::Mat out(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out.at<double>(r, c) = h(r, c);
  }
  return out;
}

// A frame showing `reference` through frame_from_reference on a grey background, with noise.
features::GrayImage FrameShowing(const features::GrayImage& reference, const Eigen::Matrix3d& frame_from_reference) {
  cv::Mat frame(480, 640, CV_8UC1, cv::Scalar(128));
  const cv::Mat source(reference.height, reference.width, CV_8UC1, const_cast<uint8_t*>(reference.pixels.data()));
  cv::warpPerspective(source, frame, Homography(frame_from_reference), frame.size(), cv::INTER_LINEAR,
                      cv::BORDER_TRANSPARENT);
  cv::Mat noise(frame.size(), CV_16SC1);
  cv::RNG(7).fill(noise, cv::RNG::NORMAL, 0, 6);
  cv::Mat noisy;
  frame.convertTo(noisy, CV_16SC1);
  noisy += noise;
  noisy.convertTo(frame, CV_8UC1);
  features::GrayImage out{640, 480, {}};
  out.pixels.assign(frame.data, frame.data + frame.total());
  return out;
}

// The quad of a 200 x 150 reference, 0.4 x 0.3 m, 1.5 m in front of a pinhole camera and
// turned 30 deg about the vertical.
struct Scene {
  Camera camera = Camera::Pinhole(640, 480, 500, 500, 319.5, 239.5);
  Rigid3d world_from_camera;  // identity: the camera frame is the world's
  std::array<Eigen::Vector3d, 4> corners_world;
  Scene() {
    const Eigen::Matrix3d turn = Eigen::AngleAxisd(30 * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
    const Eigen::Vector3d centre(0.05, -0.02, 1.5);
    const std::array<Eigen::Vector2d, 4> local = {Eigen::Vector2d(-0.2, -0.15), Eigen::Vector2d(0.2, -0.15),
                                                  Eigen::Vector2d(0.2, 0.15), Eigen::Vector2d(-0.2, 0.15)};
    for (int k = 0; k < 4; ++k) corners_world[k] = centre + turn * Eigen::Vector3d(local[k].x(), local[k].y(), 0);
  }
};

std::vector<Eigen::Vector2d> QuadInFrame(const Eigen::Matrix3d& h, int width, int height, double inset) {
  std::vector<Eigen::Vector2d> out;
  for (const Eigen::Vector2d& c : {Eigen::Vector2d(inset, inset), Eigen::Vector2d(width - inset, inset),
                                   Eigen::Vector2d(width - inset, height - inset), Eigen::Vector2d(inset, height - inset)}) {
    const Eigen::Vector3d p = h * c.homogeneous();
    out.push_back(p.head<2>() / p.z());
  }
  return out;
}

TEST(PlacementAppearance, TheQuadsHomographyTakesReferencePixelsWhereTheCameraSeesThem) {
  const Scene scene;
  const std::optional<Eigen::Matrix3d> h = FrameFromReference(scene.camera, scene.world_from_camera, scene.corners_world, 200, 150);
  ASSERT_TRUE(h.has_value());
  // The reference's centre pixel (99.5, 74.5) is the quad's centre.
  const Eigen::Vector3d centre_world = 0.25 * (scene.corners_world[0] + scene.corners_world[1] +
                                               scene.corners_world[2] + scene.corners_world[3]);
  const Eigen::Vector3d mapped = *h * Eigen::Vector3d(99.5, 74.5, 1);
  const std::optional<Eigen::Vector2d> seen = scene.camera.Project(centre_world);
  ASSERT_TRUE(seen.has_value());
  EXPECT_LT((mapped.head<2>() / mapped.z() - *seen).norm(), 0.01);

  // Behind the camera: no homography.
  std::array<Eigen::Vector3d, 4> behind = scene.corners_world;
  for (Eigen::Vector3d& c : behind) c.z() = -c.z();
  EXPECT_FALSE(FrameFromReference(scene.camera, scene.world_from_camera, behind, 200, 150).has_value());
}

TEST(PlacementAppearance, TheRightReferenceCorrelatesALookAlikeAndAShiftedPlaceDoNot) {
  const Scene scene;
  const Eigen::Matrix3d h = *FrameFromReference(scene.camera, scene.world_from_camera, scene.corners_world, 200, 150);
  const features::GrayImage reference = Texture(200, 150, 1);
  const features::GrayImage lookalike = Texture(200, 150, 2);  // same size, other design
  const features::GrayImage frame = FrameShowing(reference, h);
  const std::vector<Eigen::Vector2d> outline = QuadInFrame(h, 200, 150, 4);

  const std::optional<double> right = ReferenceCorrelation(frame, reference, h, outline);
  const std::optional<double> other = ReferenceCorrelation(frame, lookalike, h, outline);
  ASSERT_TRUE(right.has_value());
  ASSERT_TRUE(other.has_value());
  EXPECT_GT(*right, 0.9);
  EXPECT_LT(*other, 0.3);

  // The placement 12 px off (a wrong place, or a pose that far off): much lower.
  Eigen::Matrix3d shifted = Eigen::Matrix3d::Identity();
  shifted(0, 2) = 12;
  const std::optional<double> off = ReferenceCorrelation(frame, reference, shifted * h, QuadInFrame(shifted * h, 200, 150, 4));
  ASSERT_TRUE(off.has_value());
  EXPECT_LT(*off, 0.5);

  // Nothing to compare: a flat frame, or an outline under min_pixels.
  features::GrayImage flat{640, 480, std::vector<uint8_t>(640 * 480, 90)};
  EXPECT_FALSE(ReferenceCorrelation(flat, reference, h, outline).has_value());
  const std::vector<Eigen::Vector2d> tiny = {outline[0], outline[0] + Eigen::Vector2d(5, 0), outline[0] + Eigen::Vector2d(5, 5)};
  EXPECT_FALSE(ReferenceCorrelation(frame, reference, h, tiny).has_value());
}

}  // namespace
}  // namespace a3d::roi

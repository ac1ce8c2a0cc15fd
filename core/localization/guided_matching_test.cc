// Guided matching around a pose prior (guided_matching.h): points of a wall seen through the
// glasses' fisheye, their keypoints where the true pose images them. A prior a degree off
// still finds them; look-alike keypoints elsewhere in the frame (the shops' repeated
// packages), which defeat a ratio test against the whole frame, do not confuse it; a
// look-alike inside the window, a far descriptor and points out of view give no match.

#include "core/localization/guided_matching.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "core/camera/camera_testing.h"

namespace a3d::localization {
namespace {

struct Scene {
  Camera camera = testing::SimSceneFisheye();
  std::vector<Eigen::Vector3d> points_world;
  features::Descriptors point_descriptors;
  features::FrameFeatures frame;
  std::vector<int> keypoint_of_point;  // -1: not imaged
};

// A random 8-bit descriptor of about a SIFT row's norm (512).
Eigen::Matrix<uint8_t, 1, 128> RandomDescriptor(std::mt19937* rng) {
  std::uniform_int_distribution<int> value(0, 80);
  Eigen::Matrix<uint8_t, 1, 128> row;
  for (int i = 0; i < 128; ++i) row(i) = static_cast<uint8_t>(value(*rng));
  return row;
}

Eigen::Matrix<uint8_t, 1, 128> Perturbed(const Eigen::Matrix<uint8_t, 1, 128>& row, int amplitude, std::mt19937* rng) {
  std::uniform_int_distribution<int> noise(-amplitude, amplitude);
  Eigen::Matrix<uint8_t, 1, 128> out;
  for (int i = 0; i < 128; ++i) out(i) = static_cast<uint8_t>(std::clamp(row(i) + noise(*rng), 0, 255));
  return out;
}

void AddKeypoint(const Eigen::Vector2d& pixel, const Eigen::Matrix<uint8_t, 1, 128>& descriptor, Scene* scene) {
  features::Keypoint keypoint;
  keypoint.pixel = pixel.cast<float>();
  scene->frame.keypoints.push_back(keypoint);
  scene->frame.descriptors.conservativeResize(scene->frame.descriptors.rows() + 1, 128);
  scene->frame.descriptors.row(scene->frame.descriptors.rows() - 1) = descriptor;
}

// `count` points on a wall 2-4 m in front of the camera at the origin (true pose: identity),
// each imaged with a descriptor near its own.
Scene MakeWall(int count, std::mt19937* rng) {
  Scene scene;
  std::uniform_real_distribution<double> lateral(-1.5, 1.5), depth(2.0, 4.0);
  std::normal_distribution<double> pixel_noise(0, 0.5);
  scene.point_descriptors.resize(count, 128);
  for (int p = 0; p < count; ++p) {
    const Eigen::Vector3d point(lateral(*rng), lateral(*rng) * 0.75, depth(*rng));
    scene.points_world.push_back(point);
    scene.point_descriptors.row(p) = RandomDescriptor(rng);
    const std::optional<Eigen::Vector2d> pixel = scene.camera.Project(point);
    if (!pixel || !scene.camera.IsInImage(*pixel)) {
      scene.keypoint_of_point.push_back(-1);
      continue;
    }
    scene.keypoint_of_point.push_back(static_cast<int>(scene.frame.keypoints.size()));
    AddKeypoint(*pixel + Eigen::Vector2d(pixel_noise(*rng), pixel_noise(*rng)), Perturbed(scene.point_descriptors.row(p), 8, rng),
                &scene);
  }
  return scene;
}

// The prior: the true pose turned by `degrees` about a tilted axis and moved by `offset_m`.
Rigid3d PriorOff(double degrees, double offset_m) {
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, 1.0, 0.2).normalized();
  return Rigid3d(RotationFromVector(axis * degrees * M_PI / 180), Eigen::Vector3d(offset_m, 0, 0));
}

struct Scored {
  int imaged = 0;
  int right = 0;
  int wrong = 0;
};

Scored Score(const Scene& scene, const std::vector<GuidedMatch>& matches) {
  Scored scored;
  for (int k : scene.keypoint_of_point) scored.imaged += k >= 0;
  for (const GuidedMatch& match : matches) {
    (scene.keypoint_of_point[match.point] == match.keypoint ? scored.right : scored.wrong) += 1;
  }
  return scored;
}

TEST(GuidedMatching, FindsThePointsFromAPriorADegreeOff) {
  std::mt19937 rng(7);
  const Scene scene = MakeWall(300, &rng);
  const Scored scored =
      Score(scene, MatchAroundPose(scene.frame, scene.camera, PriorOff(1.0, 0.02), scene.points_world, scene.point_descriptors, {}));
  ASSERT_GT(scored.imaged, 200);
  EXPECT_GE(scored.right, 0.95 * scored.imaged);
  EXPECT_EQ(scored.wrong, 0);
}

TEST(GuidedMatching, APriorFarBeyondTheWindowFindsNothingRight) {
  std::mt19937 rng(8);
  const Scene scene = MakeWall(300, &rng);
  // 10 deg is about 100 px at the centre, four windows away.
  const Scored scored =
      Score(scene, MatchAroundPose(scene.frame, scene.camera, PriorOff(10.0, 0), scene.points_world, scene.point_descriptors, {}));
  EXPECT_LT(scored.right, 0.05 * scored.imaged);
  EXPECT_EQ(scored.wrong, 0);  // the descriptors of other points are too far to be taken
}

TEST(GuidedMatching, LookAlikesElsewhereInTheFrameDoNotConfuseIt) {
  std::mt19937 rng(9);
  Scene scene = MakeWall(300, &rng);
  // Every imaged point's package repeats 150 px to the right (or left near the border).
  // Each copy is as near the point's descriptor as the true keypoint is.
  for (size_t p = 0; p < scene.points_world.size(); ++p) {
    if (scene.keypoint_of_point[p] < 0) continue;
    const Eigen::Vector2d pixel = scene.frame.keypoints[scene.keypoint_of_point[p]].pixel.cast<double>();
    const double shift = pixel.x() < scene.camera.width - 200 ? 150 : -150;
    AddKeypoint(pixel + Eigen::Vector2d(shift, 0), Perturbed(scene.point_descriptors.row(static_cast<Eigen::Index>(p)), 8, &rng),
                &scene);
  }
  // Against the whole frame, the ratio test rejects nearly all of them.
  const std::vector<features::DescriptorMatch> global = features::MatchDescriptors(scene.point_descriptors, scene.frame.descriptors, 0.8);
  const Scored scored =
      Score(scene, MatchAroundPose(scene.frame, scene.camera, PriorOff(1.0, 0.02), scene.points_world, scene.point_descriptors, {}));
  EXPECT_LT(static_cast<int>(global.size()), 0.2 * scored.imaged);
  EXPECT_GE(scored.right, 0.95 * scored.imaged);
  EXPECT_EQ(scored.wrong, 0);
}

TEST(GuidedMatching, ALookAlikeInsideTheWindowLeavesThePointUnmatched) {
  std::mt19937 rng(10);
  Scene scene = MakeWall(1, &rng);
  scene.points_world[0] = Eigen::Vector3d(0.1, 0.1, 3.0);
  scene.frame = {};
  const Eigen::Vector2d pixel = *scene.camera.Project(scene.points_world[0]);
  AddKeypoint(pixel, Perturbed(scene.point_descriptors.row(0), 8, &rng), &scene);
  const std::vector<GuidedMatch> alone =
      MatchAroundPose(scene.frame, scene.camera, Rigid3d(), scene.points_world, scene.point_descriptors, {});
  ASSERT_EQ(alone.size(), 1u);
  AddKeypoint(pixel + Eigen::Vector2d(10, 0), Perturbed(scene.point_descriptors.row(0), 8, &rng), &scene);
  EXPECT_TRUE(MatchAroundPose(scene.frame, scene.camera, Rigid3d(), scene.points_world, scene.point_descriptors, {}).empty());
}

TEST(GuidedMatching, AFarDescriptorPointsBehindAndOutOfViewGiveNoMatch) {
  std::mt19937 rng(11);
  Scene scene;
  scene.points_world = {{0, 0, 3.0}, {0, 0, -3.0}, {50.0, 0, 0.5}};
  scene.point_descriptors.resize(3, 128);
  for (int p = 0; p < 3; ++p) scene.point_descriptors.row(p) = RandomDescriptor(&rng);
  // At the first point's pixel, an unrelated descriptor (about 330 away).
  AddKeypoint(*scene.camera.Project(scene.points_world[0]), RandomDescriptor(&rng), &scene);
  EXPECT_TRUE(MatchAroundPose(scene.frame, scene.camera, Rigid3d(), scene.points_world, scene.point_descriptors, {}).empty());
  // The same keypoint with the first point's descriptor: only that point is matched.
  scene.frame.descriptors.row(0) = Perturbed(scene.point_descriptors.row(0), 8, &rng);
  const std::vector<GuidedMatch> matches =
      MatchAroundPose(scene.frame, scene.camera, Rigid3d(), scene.points_world, scene.point_descriptors, {});
  ASSERT_EQ(matches.size(), 1u);
  EXPECT_EQ(matches[0].point, 0);
  EXPECT_EQ(matches[0].keypoint, 0);
}

TEST(GuidedMatching, AKeypointClaimedByTwoPointsGoesToTheNearerDescriptor) {
  std::mt19937 rng(12);
  Scene scene;
  scene.points_world = {{0, 0, 3.0}, {0.01, 0, 3.0}};  // 2 px apart
  scene.point_descriptors.resize(2, 128);
  scene.point_descriptors.row(0) = RandomDescriptor(&rng);
  scene.point_descriptors.row(1) = Perturbed(scene.point_descriptors.row(0), 12, &rng);
  const Eigen::Matrix<uint8_t, 1, 128> nearer_the_second = Perturbed(scene.point_descriptors.row(1), 2, &rng);
  AddKeypoint(*scene.camera.Project(scene.points_world[0]), nearer_the_second, &scene);
  const std::vector<GuidedMatch> matches =
      MatchAroundPose(scene.frame, scene.camera, Rigid3d(), scene.points_world, scene.point_descriptors, {});
  ASSERT_EQ(matches.size(), 1u);
  EXPECT_EQ(matches[0].point, 1);
}

}  // namespace
}  // namespace a3d::localization

// Gaze rays against a known mesh (a wall 3 m ahead with a 40 cm panel at 1.5 m in front of
// its centre), through a pinhole and through the glasses' fisheye; the pose at each sample's
// own time; and the samples that must stay unmapped.

#include "core/gaze/gaze_mapping.h"

#include "core/camera/camera_testing.h"
#include "core/fusion/fusion_testing.h"

#include <cmath>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace a3d::gaze {
namespace {

// Quads as two triangles: the wall z = 3 (x, y in [-5, 5]) and the panel z = 1.5
// (x, y in [-0.2, 0.2]), in world coordinates; the camera at the origin looks along +z.
std::unique_ptr<RaycastScene> WallWithPanel() {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3i> faces;
  auto quad = [&](float half, float z) {
    const int base = static_cast<int>(vertices.size());
    vertices.insert(vertices.end(), {{-half, -half, z}, {half, -half, z}, {half, half, z}, {-half, half, z}});
    faces.push_back({base, base + 1, base + 2});
    faces.push_back({base, base + 2, base + 3});
  };
  quad(5, 3);
  quad(0.2f, 1.5f);
  absl::StatusOr<std::unique_ptr<RaycastScene>> scene = RaycastScene::Create(vertices, faces);
  EXPECT_TRUE(scene.ok()) << scene.status();
  return *std::move(scene);
}

GazeSample Sample(int64_t t_ns, const Eigen::Vector2d& pixel, bool valid = true) {
  GazeSample sample;
  sample.timestamp_ns = t_ns;
  sample.gaze_px = pixel;
  sample.valid = valid;
  return sample;
}

const std::vector<TimedPose> kStill = {{0, Rigid3d::Identity()}, {33'333'333, Rigid3d::Identity()}};

TEST(MapGaze, TheNearestSurfaceIsHitSoTheOccluderWins) {
  const std::unique_ptr<RaycastScene> scene = WallWithPanel();
  const Camera camera = Camera::Pinhole(640, 480, 500, 500, 319.5, 239.5);
  const std::vector<GazeHit> hits = MapGaze({Sample(10'000'000, {319.5, 239.5}), Sample(20'000'000, {319.5 + 250, 239.5})},
                                            kStill, camera, *scene, {});
  ASSERT_EQ(hits.size(), 2u);
  ASSERT_TRUE(hits[0].hit());
  EXPECT_NEAR(hits[0].distance_m, 1.5, 1e-4);
  EXPECT_GE(hits[0].face, 2);  // the panel's faces
  EXPECT_NEAR(hits[0].point_world.z(), 1.5, 1e-4);
  ASSERT_TRUE(hits[1].hit());  // 26.6 deg to the side: past the panel, onto the wall
  EXPECT_LE(hits[1].face, 1);
  EXPECT_NEAR(hits[1].point_world.z(), 3.0, 1e-4);
  EXPECT_NEAR(hits[1].point_world.x(), 1.5, 1e-3);  // 3 m * 250 / 500
}

TEST(MapGaze, ThroughTheFisheyeTheGazedPointComesBack) {
  const std::unique_ptr<RaycastScene> scene = WallWithPanel();
  const Camera camera = testing::SimSceneFisheye();
  const Rigid3d world_from_camera(Eigen::Quaterniond(Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitY())),
                                  Eigen::Vector3d(0.3, -0.2, 0.0));
  const std::vector<TimedPose> poses = {{0, world_from_camera}, {33'333'333, world_from_camera}};
  // Points on the wall far off-centre, where the distortion is strongest.
  for (const Eigen::Vector3d& target : {Eigen::Vector3d(2.5, 1.8, 3.0), Eigen::Vector3d(-2.0, -1.5, 3.0)}) {
    const std::optional<Eigen::Vector2d> pixel = camera.Project(world_from_camera.Inverse() * target);
    ASSERT_TRUE(pixel && camera.IsInImage(*pixel));
    const std::vector<GazeHit> hits = MapGaze({Sample(5'000'000, *pixel)}, poses, camera, *scene, {});
    ASSERT_TRUE(hits[0].hit()) << GazeHitStatusName(hits[0].status);
    EXPECT_LT((hits[0].point_world - target).norm(), 1e-3) << hits[0].point_world.transpose();
  }
}

TEST(InterpolatePose, BetweenFramesAtTheSamplesOwnTime) {
  const Rigid3d a = Rigid3d::Identity();
  const Rigid3d b(Eigen::Quaterniond(Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitY())), Eigen::Vector3d(0.1, 0, 0));
  const std::vector<TimedPose> poses = {{1'000'000'000, a}, {1'040'000'000, b}, {2'000'000'000, a}};
  const std::optional<Rigid3d> quarter = InterpolatePose(poses, 1'010'000'000, 70'000'000);
  ASSERT_TRUE(quarter.has_value());
  EXPECT_NEAR(quarter->translation.x(), 0.025, 1e-12);
  EXPECT_NEAR(Eigen::AngleAxisd(quarter->rotation).angle(), 0.05, 1e-9);
  const std::optional<Rigid3d> exact = InterpolatePose(poses, 1'040'000'000, 70'000'000);
  ASSERT_TRUE(exact.has_value());
  EXPECT_NEAR(exact->translation.x(), 0.1, 1e-15);
  EXPECT_FALSE(InterpolatePose(poses, 999'999'999, 70'000'000).has_value()) << "before the first pose";
  EXPECT_FALSE(InterpolatePose(poses, 2'000'000'001, 70'000'000).has_value()) << "after the last pose";
  EXPECT_FALSE(InterpolatePose(poses, 1'500'000'000, 70'000'000).has_value()) << "across a 0.96 s loss";
  EXPECT_FALSE(InterpolatePose({}, 0, 70'000'000).has_value());
}

TEST(MapGaze, SamplesThatCannotBeMappedStayInvalidWithTheReason) {
  const std::unique_ptr<RaycastScene> scene = WallWithPanel();
  const Camera camera = Camera::Pinhole(640, 480, 500, 500, 319.5, 239.5);
  const Rigid3d looking_up(Eigen::Quaterniond(Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitX())), Eigen::Vector3d::Zero());
  const std::vector<TimedPose> poses = {{0, Rigid3d::Identity()}, {33'333'333, Rigid3d::Identity()},
                                        {1'000'000'000, looking_up}, {1'033'333'333, looking_up}};
  const std::vector<GazeHit> hits = MapGaze(
      {Sample(10'000'000, {320, 240}, /*valid=*/false), Sample(11'000'000, {700, 240}), Sample(12'000'000, {-1, 240}),
       Sample(500'000'000, {320, 240}), Sample(1'010'000'000, {320, 240}), Sample(13'000'000, {320, 240})},
      poses, camera, *scene, {});
  ASSERT_EQ(hits.size(), 6u);
  EXPECT_EQ(hits[0].status, GazeHitStatus::kInvalidSample);
  EXPECT_EQ(hits[1].status, GazeHitStatus::kOutsideImage);
  EXPECT_EQ(hits[2].status, GazeHitStatus::kOutsideImage);
  EXPECT_EQ(hits[3].status, GazeHitStatus::kNoPose);   // between 33 ms and 1 s: a lost stretch
  EXPECT_EQ(hits[4].status, GazeHitStatus::kNoSurface);  // looking along the wall's plane, past it
  EXPECT_EQ(hits[5].status, GazeHitStatus::kHit);
  for (int i = 0; i < 5; ++i) {
    EXPECT_FALSE(hits[i].hit());
    EXPECT_EQ(hits[i].face, -1);
    EXPECT_EQ(hits[i].point_world, Eigen::Vector3d::Zero());
  }
  EXPECT_EQ(GazeHitStatusName(hits[3].status), "no_pose");
}

// The scan saw the panel reaching to x = 0.6 m; the mesh kept only its part to x = 0.2 (the
// fusion lost the rest: a hole). The free space carved from the scan's depth ends before
// the whole panel, and behind it nothing was seen.
fusion::FreeSpaceGrid FreeSpaceOfTheWholePanel(const Camera& camera) {
  fusion::FreeSpaceOptions options;
  options.pixel_stride = 1;
  fusion::FreeSpaceGrid grid(options);
  const features::DepthImage depth = fusion::testing::RenderDepth(
      camera, Rigid3d::Identity(), [](const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
        const double to_panel = (1.5 - o.z()) / d.z();
        const Eigen::Vector3d p = o + to_panel * d;
        if (p.x() >= -0.2 && p.x() <= 0.6 && std::abs(p.y()) <= 0.2) return to_panel;
        return (3.0 - o.z()) / d.z();
      });
  EXPECT_TRUE(grid.Carve(depth, camera, Rigid3d::Identity()).ok());
  return grid;
}

TEST(MapGaze, ARayThroughAHoleNearTheMeshStopsWhereTheScanStoppedSeeing) {
  const std::unique_ptr<RaycastScene> scene = WallWithPanel();
  const Camera camera = Camera::Pinhole(640, 480, 500, 500, 319.5, 239.5);
  const fusion::FreeSpaceGrid free_space = FreeSpaceOfTheWholePanel(camera);
  const auto pixel_at = [](double x_m, double z_m) { return Eigen::Vector2d(319.5 + 500 * x_m / z_m, 239.5); };
  const std::vector<GazeSample> samples = {
      Sample(10'000'000, pixel_at(0.0, 1.5)),    // the panel the mesh has
      Sample(11'000'000, pixel_at(0.3, 1.5)),    // the lost part, 10 cm from the mesh's edge
      Sample(12'000'000, pixel_at(0.55, 1.5)),   // the lost part, 35 cm from any mesh
      Sample(13'000'000, pixel_at(1.5, 3.0))};   // past the panel onto the wall the scan saw
  const std::vector<GazeHit> checked = MapGaze(samples, kStill, camera, *scene, {}, &free_space);
  const std::vector<GazeHit> unchecked = MapGaze(samples, kStill, camera, *scene, {});
  ASSERT_EQ(checked.size(), 4u);
  EXPECT_EQ(checked[0].status, GazeHitStatus::kHit);
  EXPECT_NEAR(checked[0].point_world.z(), 1.5, 1e-4);
  // Without the free space the ray goes on to the wall, 1.5 m behind the surface looked at.
  EXPECT_EQ(unchecked[1].status, GazeHitStatus::kHit);
  EXPECT_NEAR(unchecked[1].point_world.z(), 3.0, 1e-4);
  // With it, the point is where the scan stopped seeing free space: the panel less the
  // carving margin (4 cm), within a cell.
  EXPECT_EQ(checked[1].status, GazeHitStatus::kUnobserved);
  EXPECT_TRUE(checked[1].has_point());
  EXPECT_FALSE(checked[1].hit());
  EXPECT_EQ(checked[1].face, -1);
  EXPECT_NEAR(checked[1].point_world.z(), 1.46, 0.025);
  EXPECT_NEAR(checked[1].distance_m, checked[1].point_world.norm(), 1e-9);
  EXPECT_EQ(GazeHitStatusName(checked[1].status), "unobserved");
  // Far from every surface of the mesh the entry could be unobserved air: the hit stays.
  EXPECT_EQ(checked[2].status, GazeHitStatus::kHit);
  EXPECT_NEAR(checked[2].point_world.z(), 3.0, 1e-4);
  // Seen all the way: a hit.
  EXPECT_EQ(checked[3].status, GazeHitStatus::kHit);
  EXPECT_NEAR(checked[3].point_world.z(), 3.0, 1e-4);
  // A tighter edge distance drops the near one too; a looser one takes the far one.
  GazeMappingOptions tight;
  tight.unobserved.max_edge_distance_m = 0.05;
  EXPECT_EQ(MapGaze(samples, kStill, camera, *scene, tight, &free_space)[1].status, GazeHitStatus::kHit);
  GazeMappingOptions loose;
  loose.unobserved.max_edge_distance_m = 0.5;
  EXPECT_EQ(MapGaze(samples, kStill, camera, *scene, loose, &free_space)[2].status, GazeHitStatus::kUnobserved);
}

}  // namespace
}  // namespace a3d::gaze

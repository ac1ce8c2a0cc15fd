#include "core/eval/observed_surface.h"

#include <Eigen/Geometry>

#include "core/eval/mesh_metrics.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace a3d {
namespace {

using ::testing::HasSubstr;

// The quad a, b, c, d (counter-clockwise) as two faces appended to `mesh`.
void AddQuad(TriangleMesh& mesh, const Eigen::Vector3f& a, const Eigen::Vector3f& b,
             const Eigen::Vector3f& c, const Eigen::Vector3f& d) {
  const int first = static_cast<int>(mesh.vertices.size());
  mesh.vertices.insert(mesh.vertices.end(), {a, b, c, d});
  mesh.faces.emplace_back(first, first + 1, first + 2);
  mesh.faces.emplace_back(first, first + 2, first + 3);
}

// The wall y = y_m, x in [-3, 3], z in [0, 3].
void AddWall(TriangleMesh& mesh, float y_m) {
  AddQuad(mesh, {-3, y_m, 0}, {3, y_m, 0}, {3, y_m, 3}, {-3, y_m, 3});
}

// 320x240, f = 250 px: a field of view of about 65 x 51 degrees.
Camera TestCamera() { return Camera::Pinhole(320, 240, 250, 250, 159.5, 119.5); }

// A camera at `eye` looking along world +y, image x along world +x, image y down (-z).
Rigid3d LookingAlongY(const Eigen::Vector3d& eye) {
  Eigen::Matrix3d world_from_camera_rotation;
  world_from_camera_rotation.col(0) = Eigen::Vector3d::UnitX();
  world_from_camera_rotation.col(1) = -Eigen::Vector3d::UnitZ();
  world_from_camera_rotation.col(2) = Eigen::Vector3d::UnitY();
  return Rigid3d(Eigen::Quaterniond(world_from_camera_rotation), eye);
}

ObservedSurface Observe(const TriangleMesh& truth, const std::vector<Rigid3d>& poses,
                        const ObservedSurfaceOptions& options = {}) {
  const std::unique_ptr<RaycastScene> scene = RaycastScene::Create(truth).value();
  absl::StatusOr<ObservedSurface> observed = ObservedSurface::FromScan(*scene, TestCamera(), poses, options);
  EXPECT_TRUE(observed.ok()) << observed.status();
  return std::move(observed).value();
}

TEST(ObservedSurfaceTest, TheWallIsObservedInsideTheFieldOfViewOnly) {
  TriangleMesh truth;
  AddWall(truth, 2.0f);
  const ObservedSurface observed = Observe(truth, {LookingAlongY({0, 0, 1.5})});
  EXPECT_EQ(observed.frames_cast(), 1);
  EXPECT_EQ(observed.depth_returns(), 320 * 240);
  EXPECT_TRUE(observed.Observed({0, 2, 1.5}));
  EXPECT_TRUE(observed.Observed({1.2f, 2, 0.7f}));   // near the image corner (+-1.28, 1.5 -+ 0.96)
  EXPECT_FALSE(observed.Observed({1.5f, 2, 1.5f}));  // beyond the image's right edge
  EXPECT_FALSE(observed.Observed({0, 2, 0.3f}));     // below its bottom edge
  EXPECT_FALSE(observed.Observed({0, 1.9f, 1.5f}));  // 10 cm in front of the wall: no surface there
}

TEST(ObservedSurfaceTest, WhatAnOccluderHidesIsNotObserved) {
  TriangleMesh truth;
  AddWall(truth, 3.0f);
  // A 40 cm panel 1 m in front of the camera, facing it, hides the middle of the wall.
  AddQuad(truth, {-0.2f, 1, 1.3f}, {0.2f, 1, 1.3f}, {0.2f, 1, 1.7f}, {-0.2f, 1, 1.7f});
  const ObservedSurface observed = Observe(truth, {LookingAlongY({0, 0, 1.5})});
  EXPECT_TRUE(observed.Observed({0, 1, 1.5}));      // the panel
  EXPECT_FALSE(observed.Observed({0, 3, 1.5}));     // the wall behind it
  EXPECT_TRUE(observed.Observed({1.5f, 3, 1.5f}));  // the wall beside it
  // From a second pose 1.5 m to the side, the hidden part comes into view.
  ObservedSurfaceOptions every_pose;
  every_pose.frame_stride = 1;
  const ObservedSurface two =
      Observe(truth, {LookingAlongY({0, 0, 1.5}), LookingAlongY({1.5, 0, 1.5})}, every_pose);
  EXPECT_TRUE(two.Observed({0, 3, 1.5}));
}

TEST(ObservedSurfaceTest, DepthOutsideTheSensorRangeIsNotObserved) {
  TriangleMesh truth;
  AddWall(truth, 5.0f);
  AddQuad(truth, {-0.18f, 0.3f, 1.4f}, {-0.05f, 0.3f, 1.4f}, {-0.05f, 0.3f, 1.6f}, {-0.18f, 0.3f, 1.6f});
  const ObservedSurface observed = Observe(truth, {LookingAlongY({0, 0, 1.5})});
  EXPECT_FALSE(observed.Observed({1.5f, 5, 1.5f}));     // 5 m > max_range_m 4.5
  EXPECT_FALSE(observed.Observed({-0.1f, 0.3f, 1.5f}));  // 0.3 m < min_range_m 0.5
  EXPECT_EQ(observed.depth_returns(), 0);
  ObservedSurfaceOptions wide;
  wide.min_range_m = 0.1;
  wide.max_range_m = 6;
  EXPECT_TRUE(Observe(truth, {LookingAlongY({0, 0, 1.5})}, wide).Observed({1.5f, 5, 1.5f}));
  EXPECT_TRUE(Observe(truth, {LookingAlongY({0, 0, 1.5})}, wide).Observed({-0.1f, 0.3f, 1.5f}));
}

TEST(ObservedSurfaceTest, GrazingSurfaceGivesNoReturn) {
  // A wall through (0, 2) turned 60 degrees away from facing the camera: the centre ray
  // meets it at |cos incidence| = 0.5.
  TriangleMesh truth;
  const float c = 0.5f, s = std::sqrt(3.0f) / 2;  // its direction in the x-y plane
  AddQuad(truth, {-3 * c, 2 - 3 * s, 0}, {3 * c, 2 + 3 * s, 0}, {3 * c, 2 + 3 * s, 3}, {-3 * c, 2 - 3 * s, 3});
  ObservedSurfaceOptions strict;
  strict.grazing_cos_min = 0.7;
  EXPECT_TRUE(Observe(truth, {LookingAlongY({0, 0, 1.5})}).Observed({0, 2, 1.5}));
  EXPECT_FALSE(Observe(truth, {LookingAlongY({0, 0, 1.5})}, strict).Observed({0, 2, 1.5}));
}

TEST(ObservedSurfaceTest, FrameStrideCastsEveryNthPose) {
  TriangleMesh truth;
  AddWall(truth, 2.0f);
  std::vector<Rigid3d> poses;
  for (int k = 0; k < 7; ++k) poses.push_back(LookingAlongY({0.1 * k, 0, 1.5}));
  ObservedSurfaceOptions options;
  options.frame_stride = 3;
  options.threads = 2;
  EXPECT_EQ(Observe(truth, poses, options).frames_cast(), 3);  // poses 0, 3, 6
}

TEST(ObservedSurfaceTest, BadOptionsAndCameraAreNamed) {
  TriangleMesh truth;
  AddWall(truth, 2.0f);
  const std::unique_ptr<RaycastScene> scene = RaycastScene::Create(truth).value();
  ObservedSurfaceOptions options;
  options.max_range_m = 0.2;  // below min_range_m
  absl::Status status = ObservedSurface::FromScan(*scene, TestCamera(), {}, options).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("min_range_m < max_range_m"));
  options = {};
  options.frame_stride = 0;
  EXPECT_THAT(options.Validate().message(), HasSubstr("frame_stride"));
  options = {};
  options.grazing_cos_min = 1.5;
  EXPECT_THAT(options.Validate().message(), HasSubstr("grazing_cos_min"));
  status = ObservedSurface::FromScan(*scene, Camera::Pinhole(0, 240, 250, 250, 0, 0), {}, {}).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("scan camera"));
}

TEST(ObservedSurfaceTest, CompletenessCountsOnlyTheObservedSurface) {
  // The truth: a wall the camera sees in part, and a second wall behind the camera. The
  // reconstruction: exactly the part in view. Against the observed surface it is complete;
  // against all faces (no visibility flags) it is not.
  TriangleMesh truth;
  AddWall(truth, 2.0f);
  AddWall(truth, -2.0f);
  TriangleMesh seen;
  AddQuad(seen, {-1.4f, 2, 0.4f}, {1.4f, 2, 0.4f}, {1.4f, 2, 2.6f}, {-1.4f, 2, 2.6f});
  const std::unique_ptr<RaycastScene> truth_scene = RaycastScene::Create(truth).value();
  const ObservedSurface observed = Observe(truth, {LookingAlongY({0, 0, 1.5})});
  MeshMetricsOptions options;
  options.sample_spacing_m = 0.02;
  const MeshMetrics on_observed = ComputeMeshMetrics(seen, truth, *truth_scene, options, &observed).value();
  EXPECT_STREQ(on_observed.reference_surface, "scan-observed");
  EXPECT_DOUBLE_EQ(on_observed.completeness, 1.0);
  // The view covers 2.56 m x 1.92 m of the wall; along its 8.96 m border the reference
  // reaches out by at most a pixel footprint (7.1 mm at 2 m where the incidence cosine is
  // 0.8), a cell diagonal (7.1 mm) and the 2 cm sampling's granularity.
  EXPECT_GT(on_observed.reference_area_m2, 2.56 * 1.92);
  EXPECT_LE(on_observed.reference_area_m2, 2.56 * 1.92 + 8.96 * 0.0175);
  const MeshMetrics on_all = ComputeMeshMetrics(seen, truth, *truth_scene, options).value();
  EXPECT_STREQ(on_all.reference_surface, "visible faces");
  EXPECT_NEAR(on_all.reference_area_m2, 36.0, 1e-6);
  EXPECT_LT(on_all.completeness, 0.2);
}

}  // namespace
}  // namespace a3d

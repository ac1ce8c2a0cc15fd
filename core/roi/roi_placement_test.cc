#include "core/roi/roi_placement.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

namespace a3d::roi {
namespace {

// A wall at z = 2 m seen by pinhole cameras near the origin looking along +z; a package
// front (0.4 x 0.3 m) on it. An optional occluder (a board at z = 1.5 m) covers x < 0.
constexpr double kWallZ = 2.0;
const std::array<Eigen::Vector3d, 4> kPackage = {Eigen::Vector3d(-0.2, -0.15, kWallZ), Eigen::Vector3d(0.2, -0.15, kWallZ),
                                                 Eigen::Vector3d(0.2, 0.15, kWallZ), Eigen::Vector3d(-0.2, 0.15, kWallZ)};

void AddQuad(TriangleMesh* mesh, const Eigen::Vector3f& a, const Eigen::Vector3f& b, const Eigen::Vector3f& c,
             const Eigen::Vector3f& d) {
  const int base = static_cast<int>(mesh->vertices.size());
  mesh->vertices.insert(mesh->vertices.end(), {a, b, c, d});
  mesh->faces.emplace_back(base, base + 1, base + 2);
  mesh->faces.emplace_back(base, base + 2, base + 3);
}

// With an occluder: a board at z = 1.5 m covering x < occluder_edge_x.
TriangleMesh Wall(bool with_occluder, float occluder_edge_x = -0.05f) {
  TriangleMesh mesh;
  const float z = static_cast<float>(kWallZ);
  AddQuad(&mesh, {-5, -5, z}, {5, -5, z}, {5, 5, z}, {-5, 5, z});
  if (with_occluder) AddQuad(&mesh, {-3, -3, 1.5f}, {occluder_edge_x, -3, 1.5f}, {occluder_edge_x, 3, 1.5f}, {-3, 3, 1.5f});
  return mesh;
}

Camera TestCamera() { return Camera::Pinhole(640, 480, 500, 500, 319.5, 239.5); }

Rigid3d CameraAt(const Eigen::Vector3d& centre_world) {
  Rigid3d pose;
  pose.translation = centre_world;
  return pose;
}

DetectedQuad DetectionFrom(const Rigid3d& world_from_camera, int roi_id, int64_t frame, double pixel_error = 0) {
  DetectedQuad d;
  d.roi_id = roi_id;
  d.frame_index = frame;
  d.score = 0.9;
  const Rigid3d camera_from_world = world_from_camera.Inverse();
  for (int k = 0; k < 4; ++k) {
    d.corners_px[k] = *TestCamera().Project(camera_from_world * kPackage[k]);
    d.corners_px[k].x() += (k % 2 ? pixel_error : -pixel_error);
  }
  return d;
}

std::vector<cv::Point2f> ToCv(const std::vector<Eigen::Vector2d>& polygon) {
  std::vector<cv::Point2f> out;
  for (const Eigen::Vector2d& p : polygon) out.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
  return out;
}

double Area(const std::vector<Eigen::Vector2d>& polygon) { return std::abs(cv::contourArea(ToCv(polygon))); }

double Iou(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b) {
  std::vector<cv::Point2f> ca = ToCv(a), cb = ToCv(b), inter;
  if (cv::contourArea(ca, true) < 0) std::reverse(ca.begin(), ca.end());
  if (cv::contourArea(cb, true) < 0) std::reverse(cb.begin(), cb.end());
  const double i = cv::intersectConvexConvex(ca, cb, inter, true);
  return i / (Area(a) + Area(b) - i);
}

std::vector<Eigen::Vector2d> ProjectedPackage(const Rigid3d& world_from_camera) {
  std::vector<Eigen::Vector2d> out;
  for (const Eigen::Vector3d& corner : kPackage) out.push_back(*TestCamera().Project(world_from_camera.Inverse() * corner));
  return out;
}

std::unique_ptr<RoiPlacementFinder> Finder(const TriangleMesh& mesh, const RoiPlacementOptions& options = {}) {
  absl::StatusOr<std::unique_ptr<RoiPlacementFinder>> finder = RoiPlacementFinder::Create(mesh, options);
  EXPECT_TRUE(finder.ok()) << finder.status();
  return std::move(finder).value();
}

TEST(SquareToQuad, MapsTheUnitSquareOntoTheCorners) {
  const std::array<Eigen::Vector2d, 4> corners = {Eigen::Vector2d(10, 20), Eigen::Vector2d(110, 30), Eigen::Vector2d(90, 140),
                                                  Eigen::Vector2d(5, 100)};
  const std::optional<Eigen::Matrix3d> h = SquareToQuad(corners);
  ASSERT_TRUE(h.has_value());
  const std::array<Eigen::Vector2d, 4> square = {Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0), Eigen::Vector2d(1, 1),
                                                 Eigen::Vector2d(0, 1)};
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector3d p = *h * square[k].homogeneous();
    EXPECT_NEAR((p.head<2>() / p.z() - corners[k]).norm(), 0, 1e-9) << "corner " << k;
  }
  EXPECT_FALSE(SquareToQuad({Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0), Eigen::Vector2d(2, 0), Eigen::Vector2d(3, 0)}));
}

TEST(RoiPlacementFinder, LiftsDetectionsToTheirPlaceOnTheMesh) {
  const TriangleMesh mesh = Wall(false);
  std::unique_ptr<RoiPlacementFinder> finder = Finder(mesh);
  const Rigid3d left = CameraAt({-0.3, 0, 0}), right = CameraAt({0.4, 0.1, 0.2});
  ASSERT_TRUE(*finder->AddDetection(TestCamera(), left, DetectionFrom(left, 3, 10)));
  ASSERT_TRUE(*finder->AddDetection(TestCamera(), right, DetectionFrom(right, 3, 11)));
  const std::vector<RoiPlacement> placements = finder->Placements();
  ASSERT_EQ(placements.size(), 1u);
  EXPECT_EQ(placements[0].roi_id, 3);
  EXPECT_EQ(placements[0].frames, 2);
  for (int k = 0; k < 4; ++k) EXPECT_LT((placements[0].corners_world[k] - kPackage[k]).norm(), 1e-3) << "corner " << k;
}

TEST(RoiPlacementFinder, OutlinesMatchTheProjectedPackageInOtherViews) {
  const TriangleMesh mesh = Wall(false);
  std::unique_ptr<RoiPlacementFinder> finder = Finder(mesh);
  // Detections 1.5 px off at the corners: the median of three views and the plane hold.
  for (int frame = 0; frame < 3; ++frame) {
    const Rigid3d pose = CameraAt({-0.2 + 0.2 * frame, 0, 0});
    ASSERT_TRUE(*finder->AddDetection(TestCamera(), pose, DetectionFrom(pose, 1, frame, frame == 1 ? 0 : 1.5)));
  }
  const std::vector<RoiPlacement> placements = finder->Placements();
  ASSERT_EQ(placements.size(), 1u);
  const Rigid3d elsewhere = CameraAt({0.5, -0.3, 0.6});  // never detected there
  const std::vector<PlacementOutline> outlines = finder->Outlines(TestCamera(), elsewhere, placements);
  ASSERT_EQ(outlines.size(), 1u);
  EXPECT_EQ(outlines[0].roi_id, 1);
  EXPECT_DOUBLE_EQ(outlines[0].visible_share, 1.0);
  EXPECT_GT(Iou(outlines[0].polygon_px, ProjectedPackage(elsewhere)), 0.98);
}

TEST(RoiPlacementFinder, OutlinesLeaveOutWhatTheMeshOccludes) {
  const TriangleMesh open_wall = Wall(false);
  std::unique_ptr<RoiPlacementFinder> finder = Finder(open_wall);
  for (int frame = 0; frame < 2; ++frame) {
    const Rigid3d pose = CameraAt({0.1 * frame, 0, 0});
    ASSERT_TRUE(*finder->AddDetection(TestCamera(), pose, DetectionFrom(pose, 1, frame)));
  }
  const std::vector<RoiPlacement> placements = finder->Placements();
  ASSERT_EQ(placements.size(), 1u);
  // The same placement seen through a scene where a board at z = 1.5 covers x < -0.05: its
  // shadow on the wall ends at x = -0.067, a third of the way across the package.
  std::unique_ptr<RoiPlacementFinder> occluded = Finder(Wall(true));
  const Rigid3d pose = CameraAt({0, 0, 0});
  const std::vector<PlacementOutline> outlines = occluded->Outlines(TestCamera(), pose, placements);
  ASSERT_EQ(outlines.size(), 1u);
  const std::vector<Eigen::Vector2d> full = ProjectedPackage(pose);
  EXPECT_NEAR(Area(outlines[0].polygon_px) / Area(full), 2.0 / 3.0, 0.07);
  const double edge_column = 319.5 + 500 * (-0.05 / 1.5);
  for (const Eigen::Vector2d& p : outlines[0].polygon_px) EXPECT_GE(p.x(), edge_column - 1e-3);
  EXPECT_NEAR(outlines[0].visible_share, 2.0 / 3.0, 0.05);

  // A board reaching x = 0.1 hides three quarters: below min_visible_share, no outline.
  std::unique_ptr<RoiPlacementFinder> mostly_hidden = Finder(Wall(true, 0.1f));
  EXPECT_TRUE(mostly_hidden->Outlines(TestCamera(), pose, placements).empty());
  RoiPlacementOptions any_share;
  any_share.min_visible_share = 0;
  EXPECT_EQ(Finder(Wall(true, 0.1f), any_share)->Outlines(TestCamera(), pose, placements).size(), 1u);
}

TEST(RoiPlacementFinder, OutlinesAreCutAtTheImageBorder) {
  std::unique_ptr<RoiPlacementFinder> finder = Finder(Wall(false));
  for (int frame = 0; frame < 2; ++frame) {
    const Rigid3d pose = CameraAt({0.1 * frame, 0, 0});
    ASSERT_TRUE(*finder->AddDetection(TestCamera(), pose, DetectionFrom(pose, 1, frame)));
  }
  const std::vector<RoiPlacement> placements = finder->Placements();
  ASSERT_EQ(placements.size(), 1u);
  // The right image border (column 639.5) is 1.28 m right of the camera's axis at 2 m.
  const Rigid3d beyond = CameraAt({-1.8, 0, 0});  // the package spans 1.6..2.0 m right: beyond it
  EXPECT_TRUE(finder->Outlines(TestCamera(), beyond, placements).empty());
  const Rigid3d cut_pose = CameraAt({-1.28, 0, 0});  // 1.08..1.48 m right: the border cuts it in half
  const std::vector<PlacementOutline> outlines = finder->Outlines(TestCamera(), cut_pose, placements);
  ASSERT_EQ(outlines.size(), 1u);
  std::vector<Eigen::Vector2d> image = {{-0.5, -0.5}, {639.5, -0.5}, {639.5, 479.5}, {-0.5, 479.5}};
  const std::vector<Eigen::Vector2d> full = ProjectedPackage(cut_pose);
  for (const Eigen::Vector2d& p : outlines[0].polygon_px) EXPECT_LE(p.x(), 639.5 + 1e-3);
  // The outline is the package's part inside the image, exactly (the cut's vertices are samples).
  std::vector<cv::Point2f> full_cv = ToCv(full), image_cv = ToCv(image), inside;
  cv::intersectConvexConvex(full_cv, image_cv, inside, true);
  std::vector<Eigen::Vector2d> expected;
  for (const cv::Point2f& p : inside) expected.emplace_back(p.x, p.y);
  EXPECT_GT(Iou(outlines[0].polygon_px, expected), 0.99);
  EXPECT_NEAR(Area(expected) / Area(full), 0.5, 0.05);
}

TEST(RoiPlacementFinder, ASingleFrameMakesNoPlacement) {
  std::unique_ptr<RoiPlacementFinder> finder = Finder(Wall(false));
  const Rigid3d pose = CameraAt({0, 0, 0});
  ASSERT_TRUE(*finder->AddDetection(TestCamera(), pose, DetectionFrom(pose, 1, 7)));
  EXPECT_TRUE(finder->Placements().empty());
  EXPECT_EQ(finder->stats().dropped_few_frames, 1);
}

TEST(RoiPlacementFinder, LookAlikesAtOnePlaceNeedAClearMajority) {
  const TriangleMesh mesh = Wall(false);
  std::vector<int64_t> contradicted;
  auto run = [&](int frames_of_roi_1, int frames_of_roi_2) {
    std::unique_ptr<RoiPlacementFinder> finder = Finder(mesh);
    int64_t frame = 0;
    for (int i = 0; i < frames_of_roi_1 + frames_of_roi_2; ++i) {
      const Rigid3d pose = CameraAt({-0.3 + 0.05 * i, 0, 0});
      EXPECT_TRUE(*finder->AddDetection(TestCamera(), pose, DetectionFrom(pose, i < frames_of_roi_1 ? 1 : 2, frame++)));
    }
    std::vector<RoiPlacement> placements = finder->Placements();
    contradicted = finder->ContradictedDetections();
    return placements;
  };
  const std::vector<RoiPlacement> clear = run(6, 2);
  ASSERT_EQ(clear.size(), 1u);
  EXPECT_EQ(clear[0].roi_id, 1);
  EXPECT_EQ(clear[0].frames, 6);
  EXPECT_EQ(contradicted, (std::vector<int64_t>{6, 7})) << "the two detections of ROI 2";
  EXPECT_TRUE(run(3, 2).empty());  // undecidable: neither
  EXPECT_EQ(contradicted, (std::vector<int64_t>{0, 1, 2, 3, 4}));
}

TEST(RoiPlacementFinder, PlacementsOfOneRoiAtTwoPlacesStaySeparate) {
  std::unique_ptr<RoiPlacementFinder> finder = Finder(Wall(false));
  for (int frame = 0; frame < 4; ++frame) {
    // Frames 2 and 3 see the package's pixels from a camera 0.5 m further left: a copy
    // 0.5 m left of it.
    const bool copy = frame >= 2;
    const Rigid3d pose = CameraAt({(copy ? -0.5 : 0.0) + 0.05 * frame, 0, 0});
    DetectedQuad d = DetectionFrom(CameraAt({0.05 * frame, 0, 0}), 1, frame);
    ASSERT_TRUE(*finder->AddDetection(TestCamera(), pose, d));
  }
  const std::vector<RoiPlacement> placements = finder->Placements();
  ASSERT_EQ(placements.size(), 2u);
  EXPECT_EQ(placements[0].frames, 2);
  EXPECT_EQ(placements[1].frames, 2);
  EXPECT_NEAR(std::abs(placements[0].corners_world[0].x() - placements[1].corners_world[0].x()), 0.5, 1e-3);
  EXPECT_TRUE(finder->ContradictedDetections().empty());
}

TEST(RoiPlacementFinder, DetectionsWhereTheMeshIsMissingAreNotLifted) {
  TriangleMesh mesh;  // a wall only to the left of x = -1
  AddQuad(&mesh, {-5, -5, 2}, {-1, -5, 2}, {-1, 5, 2}, {-5, 5, 2});
  std::unique_ptr<RoiPlacementFinder> finder = Finder(mesh);
  const Rigid3d pose = CameraAt({0, 0, 0});
  EXPECT_FALSE(*finder->AddDetection(TestCamera(), pose, DetectionFrom(pose, 1, 0)));
  EXPECT_EQ(finder->stats().too_few_hits, 1);
}

TEST(RoiPlacementFinder, DetectionsAcrossAStepAreNotPlanar) {
  TriangleMesh mesh;  // half the package's rays hit a wall 30 cm behind the other half
  AddQuad(&mesh, {-5, -5, 2}, {0, -5, 2}, {0, 5, 2}, {-5, 5, 2});
  AddQuad(&mesh, {0, -5, 2.3f}, {5, -5, 2.3f}, {5, 5, 2.3f}, {0, 5, 2.3f});
  std::unique_ptr<RoiPlacementFinder> finder = Finder(mesh);
  const Rigid3d pose = CameraAt({0, 0, 0});
  EXPECT_FALSE(*finder->AddDetection(TestCamera(), pose, DetectionFrom(pose, 1, 0)));
  EXPECT_EQ(finder->stats().not_planar, 1);
}

TEST(RoiPlacementOptions, InvalidOptionsAreNamed) {
  RoiPlacementOptions options;
  options.merge_fraction = 0;
  absl::StatusOr<std::unique_ptr<RoiPlacementFinder>> finder = RoiPlacementFinder::Create(Wall(false), options);
  ASSERT_FALSE(finder.ok());
  EXPECT_NE(finder.status().message().find("merge_fraction"), std::string::npos) << finder.status();
  options = {};
  options.min_plane_hits = 100;  // more than 7 x 7 rays
  EXPECT_NE(options.Validate().message().find("min_plane_hits"), std::string::npos);
}

}  // namespace
}  // namespace a3d::roi

// RoiProjector on hand-made planes: a 1 m square at z = 2 (10 x 10 cells of 0.1 m, two
// triangles each) seen by pinhole cameras on the z = 0 plane looking along +z, with
// polygons made by projecting 3D rectangles on the plane into each view. Expected labels
// are worked out from the geometry (which face centroids lie in which rectangle, which rays
// a front plane blocks), never from the projector.

#include "core/roi/roi_projection.h"

#include <set>

#include "core/roi/roi_regions.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace a3d::roi {
namespace {

using ::testing::HasSubstr;

constexpr double kPlaneZ = 2.0;
const Camera kCamera = Camera::Pinhole(200, 200, 200, 200, 99.5, 99.5);

// A grid of nx x ny cells in [x0, x1] x [y0, y1] at depth z, appended to `mesh`; cell (i, j)
// gives faces (a, a+1, a+n+1) (centroid 2/3 of the cell in x) and (a, a+n+1, a+n) (1/3).
void AddGrid(double x0, double x1, double y0, double y1, double z, int nx, int ny, TriangleMesh* mesh) {
  const int first = static_cast<int>(mesh->vertices.size());
  for (int j = 0; j <= ny; ++j) {
    for (int i = 0; i <= nx; ++i) mesh->vertices.emplace_back(x0 + (x1 - x0) * i / nx, y0 + (y1 - y0) * j / ny, z);
  }
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const int a = first + j * (nx + 1) + i;
      mesh->faces.emplace_back(a, a + 1, a + nx + 2);
      mesh->faces.emplace_back(a, a + nx + 2, a + nx + 1);
    }
  }
}

TriangleMesh BackPlane() {
  TriangleMesh mesh;
  AddGrid(-0.5, 0.5, -0.5, 0.5, kPlaneZ, 10, 10, &mesh);
  return mesh;
}
constexpr int kBackFaces = 200;

Rigid3d CameraAt(double x) { return Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(x, 0, 0)); }

// The rectangle [x0, x1] x [y0, y1] on the back plane as it images in a camera at `pose`.
ViewPolygon Rectangle(int roi_id, const Rigid3d& world_from_camera, double x0, double x1, double y0 = -0.5,
                      double y1 = 0.5) {
  ViewPolygon polygon{roi_id, {}};
  const Rigid3d camera_from_world = world_from_camera.Inverse();
  for (const Eigen::Vector3d& corner : {Eigen::Vector3d(x0, y0, kPlaneZ), Eigen::Vector3d(x1, y0, kPlaneZ),
                                        Eigen::Vector3d(x1, y1, kPlaneZ), Eigen::Vector3d(x0, y1, kPlaneZ)}) {
    polygon.polygon_px.push_back(*kCamera.Project(camera_from_world * corner));
  }
  return polygon;
}

RoiView View(double camera_x, std::vector<ViewPolygon> polygons) {
  return {"camera at x = " + std::to_string(camera_x), kCamera, CameraAt(camera_x), std::move(polygons)};
}

// A view from camera_x whose polygon of `roi_id` is the rectangle x in [x0, x1], full height.
RoiView ViewWithStrip(double camera_x, int roi_id, double x0, double x1) {
  return View(camera_x, {Rectangle(roi_id, CameraAt(camera_x), x0, x1)});
}

std::unique_ptr<RoiProjector> MakeProjector(const TriangleMesh& mesh, const RoiProjectionOptions& options = {}) {
  absl::StatusOr<std::unique_ptr<RoiProjector>> projector = RoiProjector::Create(mesh, options);
  EXPECT_TRUE(projector.ok()) << projector.status();
  return projector.ok() ? std::move(*projector) : nullptr;
}

RoiProjectionResult Project(const TriangleMesh& mesh, const std::vector<RoiView>& views,
                            const RoiProjectionOptions& options = {}, const std::vector<ManualRoi3d>& manual = {}) {
  std::unique_ptr<RoiProjector> projector = MakeProjector(mesh, options);
  if (!projector) return {};
  for (const RoiView& view : views) EXPECT_TRUE(projector->AddView(view).ok()) << view.name;
  absl::StatusOr<RoiProjectionResult> result = projector->Finish(manual);
  EXPECT_TRUE(result.ok()) << result.status();
  return result.ok() ? *std::move(result) : RoiProjectionResult{};
}

// The faces among the first `count` whose centroid satisfies `keep`.
std::set<int> FacesWhere(const TriangleMesh& mesh, int count, const std::function<bool(const Eigen::Vector3d&)>& keep) {
  std::set<int> faces;
  for (int face = 0; face < count; ++face) {
    if (keep(FaceCentroid(mesh, face))) faces.insert(face);
  }
  return faces;
}

std::set<int> FacesLabelled(const std::vector<int>& face_roi, int roi_id, int count) {
  std::set<int> faces;
  for (int face = 0; face < count && face < static_cast<int>(face_roi.size()); ++face) {
    if (face_roi[face] == roi_id) faces.insert(face);
  }
  return faces;
}

TEST(RoiProjectionTest, PolygonOverTheLeftHalfLabelsExactlyTheLeftHalfFaces) {
  const TriangleMesh mesh = BackPlane();
  const RoiProjectionResult result =
      Project(mesh, {ViewWithStrip(0.0, 1, -0.5, 0.0), ViewWithStrip(0.2, 1, -0.5, 0.0)});
  const std::set<int> left = FacesWhere(mesh, kBackFaces, [](const Eigen::Vector3d& c) { return c.x() < 0; });
  ASSERT_EQ(left.size(), 100u);
  EXPECT_EQ(FacesLabelled(result.face_roi, 1, kBackFaces), left);
  ASSERT_EQ(result.rois.size(), 1u);
  EXPECT_EQ(result.rois[0].faces, 100);
  EXPECT_NEAR(result.rois[0].area_m2, 0.5, 1e-6);
  EXPECT_EQ(result.stats.views, 2);
  EXPECT_EQ(result.stats.per_roi.at(1).faces_accepted, 100);
  // The margin (25 % of the 0.5 m wide box: x up to 0.125 m) gave out-votes to the cells of
  // x in [0, 0.1] (centroids at 0.033 and 0.067 m), not to the next (0.133 and 0.167 m):
  // 1 column of cells x 10 rows x 2 faces.
  EXPECT_EQ(result.stats.per_roi.at(1).faces_out_voted, 20);
}

TEST(RoiProjectionTest, PolygonVerticesAreInTheCamerasPixelCoordinatesWithoutAHalfPixelShift) {
  const TriangleMesh mesh = BackPlane();
  // Seen from x = 0, a centroid at x images at u = 100 x + 99.5 (pixel centres at integers).
  // The columns next to x = 0 have centroids at u = 89.5 + 10 k / 3: ..., 92.83, 96.17,
  // 102.83, 106.17, ... A polygon from u = 92.6 to 103.1 holds three of them per row, each
  // end 0.23 / 0.27 px inside; shifted by half a pixel either way (reading the vertices as
  // corner-origin coordinates) it would lose one of the end columns.
  const std::vector<Eigen::Vector2d> polygon = {{92.6, 40}, {103.1, 40}, {103.1, 160}, {92.6, 160}};
  RoiProjectionOptions options;
  options.min_in_votes = 1;
  const RoiProjectionResult result = Project(mesh, {View(0.0, {{1, polygon}})}, options);
  const std::set<int> expected = FacesWhere(mesh, kBackFaces, [](const Eigen::Vector3d& c) {
    const double u = 100 * c.x() + 99.5;
    return u > 92.6 && u < 103.1;
  });
  ASSERT_EQ(expected.size(), 30u);  // 3 centroid columns x 10 rows
  EXPECT_EQ(FacesLabelled(result.face_roi, 1, kBackFaces), expected);
}

// A front plane at z = 1, x in [-0.3, -0.1], the full height, hides from a camera at x = o the
// back faces whose ray crosses z = 1 inside it: (o + c.x) / 2 in [-0.3, -0.1].
TriangleMesh BackPlaneBehindAFrontPlane() {
  TriangleMesh mesh = BackPlane();
  AddGrid(-0.3, -0.1, -0.6, 0.6, 1.0, 4, 12, &mesh);
  return mesh;
}

bool HiddenFrom(double camera_x, const Eigen::Vector3d& c) {
  const double x_at_front = (camera_x + c.x()) / 2;
  return x_at_front >= -0.3 && x_at_front <= -0.1;
}

TEST(RoiProjectionTest, FacesHiddenBehindAFrontPlaneAreNotLabelledThoughTheyProjectInside) {
  const TriangleMesh mesh = BackPlaneBehindAFrontPlane();
  const std::vector<RoiView> views = {ViewWithStrip(0.0, 1, -0.5, 0.0), ViewWithStrip(0.2, 1, -0.5, 0.0)};
  const RoiProjectionResult result = Project(mesh, views);
  const std::set<int> seen_inside = FacesWhere(mesh, kBackFaces, [](const Eigen::Vector3d& c) {
    return c.x() < 0 && !HiddenFrom(0.0, c) && !HiddenFrom(0.2, c);
  });
  // Visible from both cameras: only x in (-0.2, 0); x in [-0.5, -0.2] is hidden from at least one.
  ASSERT_EQ(seen_inside.size(), 40u);
  EXPECT_EQ(FacesLabelled(result.face_roi, 1, kBackFaces), seen_inside);

  // With an occlusion tolerance deeper than the gap between the planes the hidden faces pass
  // as visible: the rays are what kept them out.
  RoiProjectionOptions lax;
  lax.occlusion_tolerance_m = 1.5;
  const RoiProjectionResult through = Project(mesh, views, lax);
  EXPECT_EQ(FacesLabelled(through.face_roi, 1, kBackFaces).size(), 100u);
}

TEST(RoiProjectionTest, ThreadsSplitTheFacesAndChangeNothing) {
  // 200 x 200 cells: 80000 faces, two blocks of faces, so two threads take one each.
  TriangleMesh mesh;
  AddGrid(-0.5, 0.5, -0.5, 0.5, kPlaneZ, 200, 200, &mesh);
  AddGrid(-0.3, -0.1, -0.6, 0.6, 1.0, 4, 12, &mesh);
  const std::vector<RoiView> views = {ViewWithStrip(0.0, 1, -0.5, 0.0), ViewWithStrip(0.2, 1, -0.5, 0.0)};
  const RoiProjectionResult one = Project(mesh, views);
  RoiProjectionOptions two_threads;
  two_threads.threads = 2;
  const RoiProjectionResult two = Project(mesh, views, two_threads);
  ASSERT_EQ(one.rois.size(), 1u);
  EXPECT_GT(one.rois[0].faces, 10000);
  EXPECT_EQ(two.face_roi, one.face_roi);
  EXPECT_EQ(two.stats.faces_in_view, one.stats.faces_in_view);
  EXPECT_EQ(two.stats.rays_cast, one.stats.rays_cast);
  EXPECT_EQ(two.stats.faces_visible, one.stats.faces_visible);
}

TEST(RoiProjectionTest, APolygonInOnlyOneViewLabelsNothingByDefault) {
  const TriangleMesh mesh = BackPlane();
  const std::vector<RoiView> views = {ViewWithStrip(0.0, 1, -0.5, 0.0), View(0.2, {})};
  const RoiProjectionResult result = Project(mesh, views);
  EXPECT_TRUE(FacesLabelled(result.face_roi, 1, kBackFaces).empty());
  EXPECT_TRUE(result.rois.empty());
  EXPECT_EQ(result.stats.per_roi.at(1).faces_in_voted, 100);
  EXPECT_EQ(result.stats.per_roi.at(1).faces_accepted, 0);

  RoiProjectionOptions one;
  one.min_in_votes = 1;
  EXPECT_EQ(FacesLabelled(Project(mesh, views, one).face_roi, 1, kBackFaces).size(), 100u);
}

TEST(RoiProjectionTest, TheVoteThresholdDropsFacesOutVotedByAnotherView) {
  const TriangleMesh mesh = BackPlane();
  // Two views say x < 0, a third x < -0.25, with a margin covering the whole plane: faces in
  // (-0.25, 0) get 2 in-votes and 1 out-vote (share 2/3), faces left of -0.25 3 in-votes.
  const std::vector<RoiView> views = {ViewWithStrip(0.0, 1, -0.5, 0.0), ViewWithStrip(0.2, 1, -0.5, 0.0),
                                      ViewWithStrip(-0.2, 1, -0.5, -0.25)};
  RoiProjectionOptions options;
  options.margin_fraction = 2.0;
  const std::set<int> left = FacesWhere(mesh, kBackFaces, [](const Eigen::Vector3d& c) { return c.x() < 0; });
  const std::set<int> far_left = FacesWhere(mesh, kBackFaces, [](const Eigen::Vector3d& c) { return c.x() < -0.25; });
  ASSERT_EQ(far_left.size(), 50u);  // 2.5 columns: the column [-0.3, -0.2] splits at -0.25

  options.vote_threshold = 0.6;
  EXPECT_EQ(FacesLabelled(Project(mesh, views, options).face_roi, 1, kBackFaces), left);
  options.vote_threshold = 0.7;
  EXPECT_EQ(FacesLabelled(Project(mesh, views, options).face_roi, 1, kBackFaces), far_left);
}

TEST(RoiProjectionTest, AFaceClaimedByTwoRoisGoesToTheOneWithMoreInVotes) {
  const TriangleMesh mesh = BackPlane();
  // ROI 1: x < 0 in two views; ROI 2: x > -0.2 in three. The overlap (-0.2, 0) goes to ROI 2.
  std::vector<RoiView> views = {
      View(0.0, {Rectangle(1, CameraAt(0.0), -0.5, 0.0), Rectangle(2, CameraAt(0.0), -0.2, 0.5)}),
      View(0.2, {Rectangle(1, CameraAt(0.2), -0.5, 0.0), Rectangle(2, CameraAt(0.2), -0.2, 0.5)}),
      ViewWithStrip(-0.2, 2, -0.2, 0.5)};
  const RoiProjectionResult result = Project(mesh, views);
  EXPECT_EQ(FacesLabelled(result.face_roi, 1, kBackFaces),
            FacesWhere(mesh, kBackFaces, [](const Eigen::Vector3d& c) { return c.x() < -0.2; }));
  EXPECT_EQ(FacesLabelled(result.face_roi, 2, kBackFaces),
            FacesWhere(mesh, kBackFaces, [](const Eigen::Vector3d& c) { return c.x() > -0.2; }));
  EXPECT_EQ(result.stats.per_roi.at(1).faces_lost_to_other_rois, 40);  // 2 columns x 10 rows x 2
  EXPECT_EQ(result.stats.per_roi.at(2).faces_lost_to_other_rois, 0);
}

TEST(RoiProjectionTest, ComponentsAreasAndCentroidsMatchTheStrips) {
  const TriangleMesh mesh = BackPlane();
  // ROI 1 is two strips in every view: x in [-0.5, -0.3] (0.2 m^2, centroid x -0.4) and
  // [0.2, 0.5] (0.3 m^2, centroid x 0.35); together 0.5 m^2 at x = (0.2 * -0.4 + 0.3 * 0.35) / 0.5.
  auto view = [](double camera_x) {
    return View(camera_x, {Rectangle(1, CameraAt(camera_x), -0.5, -0.3), Rectangle(1, CameraAt(camera_x), 0.2, 0.5)});
  };
  const RoiProjectionResult result = Project(mesh, {view(0.0), view(0.2)});
  ASSERT_EQ(result.rois.size(), 1u);
  const Roi3d& roi = result.rois[0];
  EXPECT_EQ(roi.faces, 100);
  EXPECT_NEAR(roi.area_m2, 0.5, 1e-6);
  EXPECT_NEAR(roi.centroid_world.x(), 0.05, 1e-6);
  EXPECT_NEAR(roi.centroid_world.y(), 0.0, 1e-6);
  EXPECT_NEAR(roi.centroid_world.z(), kPlaneZ, 1e-6);
  ASSERT_EQ(roi.components.size(), 2u);
  EXPECT_EQ(roi.components[0].faces, 60);
  EXPECT_NEAR(roi.components[0].area_m2, 0.3, 1e-6);
  EXPECT_NEAR(roi.components[0].centroid_world.x(), 0.35, 1e-6);
  EXPECT_EQ(roi.components[1].faces, 40);
  EXPECT_NEAR(roi.components[1].area_m2, 0.2, 1e-6);
  EXPECT_NEAR(roi.components[1].centroid_world.x(), -0.4, 1e-6);

  RoiProjectionOptions options;
  options.min_component_faces = 50;
  const RoiProjectionResult large_only = Project(mesh, {view(0.0), view(0.2)}, options);
  ASSERT_EQ(large_only.rois.size(), 1u);
  EXPECT_EQ(large_only.rois[0].faces, 60);
  EXPECT_EQ(large_only.stats.per_roi.at(1).faces_in_dropped_components, 40);
  options.min_component_faces = 0;
  options.min_component_area_m2 = 0.35;
  EXPECT_TRUE(Project(mesh, {view(0.0), view(0.2)}, options).rois.empty());
}

TEST(RoiProjectionTest, FacesSharingOnlyAVertexAreOneComponent) {
  const TriangleMesh mesh = BackPlane();
  // Cell (0, 0) is faces 0-1, cell (1, 1) faces 22-23 (diagonal: one shared vertex), cell
  // (5, 5) faces 110-111 apart from both.
  const std::vector<std::vector<int>> components = ConnectedComponents(mesh, {0, 1, 22, 23, 110, 111});
  ASSERT_EQ(components.size(), 2u);
  EXPECT_EQ(components[0], (std::vector<int>{0, 1, 22, 23}));
  EXPECT_EQ(components[1], (std::vector<int>{110, 111}));
}

ManualRoi3d Manual(int roi_id, ManualRoi3d::Kind kind) {
  ManualRoi3d manual;
  manual.roi_id = roi_id;
  manual.kind = kind;
  return manual;
}

ManualRoi3d ManualFaces(int roi_id, std::vector<int> faces) {
  ManualRoi3d manual = Manual(roi_id, ManualRoi3d::Kind::kFaces);
  manual.faces = std::move(faces);
  return manual;
}

TEST(RoiProjectionTest, ManualRoisOverrideTheVotes) {
  const TriangleMesh mesh = BackPlane();
  const std::vector<RoiView> views = {ViewWithStrip(0.0, 1, -0.5, 0.5), ViewWithStrip(0.2, 1, -0.5, 0.5)};
  ManualRoi3d box = Manual(5, ManualRoi3d::Kind::kBox);
  box.box_min_world = {0.25, -1, 1.9};
  box.box_max_world = {1, 1, 2.1};
  const ManualRoi3d face_set = ManualFaces(6, {0, 1, 2});
  ManualRoi3d square = Manual(7, ManualRoi3d::Kind::kPolygon);
  square.polygon_world = {{-0.5, -0.5, 2}, {-0.3, -0.5, 2}, {-0.3, -0.3, 2}, {-0.5, -0.3, 2}};
  ManualRoi3d elsewhere = square;  // the same square 0.5 m behind the plane: covers nothing
  elsewhere.roi_id = 8;
  for (Eigen::Vector3d& p : elsewhere.polygon_world) p.z() = 2.5;
  const RoiProjectionResult result = Project(mesh, views, {}, {box, face_set, square, elsewhere});
  for (int face = 0; face < kBackFaces; ++face) {
    const Eigen::Vector3d c = FaceCentroid(mesh, face);
    int expected = 1;
    if (c.x() > 0.25) expected = 5;
    if (c.x() < -0.3 && c.y() < -0.3) expected = 7;  // cells (0..1, 0..1): faces 0-3, 20-23
    if (face <= 2 && expected != 7) expected = 6;
    EXPECT_EQ(result.face_roi[face], expected) << "face " << face;
  }
  // Faces 0-2 lie in the square, which comes later in the list: it wins there.
  EXPECT_EQ(result.face_roi[0], 7);
  EXPECT_EQ(result.stats.per_roi.at(1).faces_automatic, 200);
  EXPECT_EQ(result.stats.per_roi.at(5).faces_manual, 50);  // 2.5 columns
  EXPECT_EQ(result.stats.per_roi.at(7).faces_manual, 8);
  EXPECT_EQ(result.stats.per_roi.at(6).faces_manual, 0);
  EXPECT_EQ(result.stats.per_roi.at(8).faces_manual, 0);
  EXPECT_EQ(result.rois.size(), 3u);  // 1, 5, 7
}

TEST(RoiProjectionTest, FacesSeenEdgeOnGetNoVote) {
  // A side wall x = 0.3, z in [2, 3], |y| < 0.5, seen from x = 0 and x = 0.1: every ray meets
  // its normal at more than acos(0.3 / 2) = 81.4 degrees.
  TriangleMesh mesh;
  AddGrid(-0.5, 0.5, 2, 3, 0, 4, 4, &mesh);  // in the plane z = 0: rotate into x = 0.3
  for (Eigen::Vector3f& v : mesh.vertices) v = Eigen::Vector3f(0.3f, v.x(), v.y());
  auto view = [&](double camera_x) {
    ViewPolygon polygon{1, {}};
    for (const Eigen::Vector3d& corner : {Eigen::Vector3d(0.3, -0.5, 2), Eigen::Vector3d(0.3, -0.5, 3),
                                          Eigen::Vector3d(0.3, 0.5, 3), Eigen::Vector3d(0.3, 0.5, 2)}) {
      polygon.polygon_px.push_back(*kCamera.Project(CameraAt(camera_x).Inverse() * corner));
    }
    return View(camera_x, {polygon});
  };
  RoiProjectionOptions up_to_80;
  up_to_80.max_view_angle_deg = 80;
  const RoiProjectionResult edge_on = Project(mesh, {view(0.0), view(0.1)}, up_to_80);
  EXPECT_TRUE(edge_on.rois.empty());
  EXPECT_EQ(edge_on.stats.faces_too_oblique, 2 * 32);
  const RoiProjectionResult labelled = Project(mesh, {view(0.0), view(0.1)});  // default: any angle
  ASSERT_EQ(labelled.rois.size(), 1u);
  EXPECT_EQ(labelled.rois[0].faces, 32);
}

TEST(RoiProjectionTest, DistortedCameraModelsTakeTheGenericProjection) {
  const TriangleMesh mesh = BackPlane();
  Camera radtan = kCamera;
  radtan.model = CameraModelType::kOpenCvRadTan;
  radtan.distortion = {0, 0, 0, 0};
  std::vector<RoiView> views = {ViewWithStrip(0.0, 1, -0.5, 0.0), ViewWithStrip(0.2, 1, -0.5, 0.0)};
  for (RoiView& view : views) view.camera = radtan;
  EXPECT_EQ(FacesLabelled(Project(mesh, views).face_roi, 1, kBackFaces),
            FacesWhere(mesh, kBackFaces, [](const Eigen::Vector3d& c) { return c.x() < 0; }));
}

TEST(RoiProjectionTest, BadOptionsAreRejectedByName) {
  auto message = [](const RoiProjectionOptions& options) { return std::string(options.Validate().message()); };
  RoiProjectionOptions options;
  EXPECT_TRUE(options.Validate().ok());
  options.min_in_votes = 0;
  EXPECT_THAT(message(options), HasSubstr("min_in_votes must be at least 1"));
  options = {};
  options.vote_threshold = 1.5;
  EXPECT_THAT(message(options), HasSubstr("vote_threshold must be in [0, 1]"));
  options = {};
  options.margin_fraction = -0.1;
  EXPECT_THAT(message(options), HasSubstr("margin_fraction"));
  options = {};
  options.occlusion_tolerance_m = std::nan("");
  EXPECT_THAT(message(options), HasSubstr("occlusion_tolerance_m"));
  options = {};
  options.min_component_faces = -1;
  EXPECT_THAT(message(options), HasSubstr("min_component_faces"));
  options = {};
  options.threads = 0;
  EXPECT_THAT(message(options), HasSubstr("threads must be in [1, 256]"));
  TriangleMesh mesh = BackPlane();
  options = {};
  options.vote_threshold = 2;
  EXPECT_FALSE(RoiProjector::Create(mesh, options).ok());
}

TEST(RoiProjectionTest, BadMeshesViewsAndManualRoisAreRejectedWithWhatIsWrong) {
  TriangleMesh broken = BackPlane();
  broken.faces[7] = {0, 1, 5000};
  const absl::StatusOr<std::unique_ptr<RoiProjector>> bad_mesh = RoiProjector::Create(broken, {});
  ASSERT_FALSE(bad_mesh.ok());
  EXPECT_THAT(std::string(bad_mesh.status().message()), HasSubstr("face 7"));

  const TriangleMesh mesh = BackPlane();
  std::unique_ptr<RoiProjector> projector = MakeProjector(mesh);
  ASSERT_NE(projector, nullptr);
  auto view_error = [&](RoiView view) { return std::string(projector->AddView(view).message()); };
  RoiView two_vertices = View(0.0, {{3, {{0, 0}, {10, 0}}}});
  two_vertices.name = "frame 12";
  EXPECT_THAT(view_error(two_vertices), HasSubstr("frame 12: polygon 0 (roi 3) has 2 vertices"));
  RoiView not_finite = ViewWithStrip(0.0, 1, -0.5, 0.0);
  not_finite.world_from_camera.translation.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THAT(view_error(not_finite), HasSubstr("world_from_camera is not finite"));
  RoiView not_unit = ViewWithStrip(0.0, 1, -0.5, 0.0);
  not_unit.world_from_camera.rotation.coeffs() *= 2;
  EXPECT_THAT(view_error(not_unit), HasSubstr("not unit"));
  RoiView roi_zero = ViewWithStrip(0.0, 0, -0.5, 0.0);
  EXPECT_THAT(view_error(roi_zero), HasSubstr("roi_id must be a positive ROI id"));
  RoiView bad_camera = ViewWithStrip(0.0, 1, -0.5, 0.0);
  bad_camera.camera.fx = 0;
  EXPECT_THAT(view_error(bad_camera), HasSubstr("camera"));
  EXPECT_EQ(projector->Finish({})->stats.views, 0);  // nothing was voted by the rejected views

  auto manual_error = [&](const ManualRoi3d& manual) {
    const absl::StatusOr<RoiProjectionResult> result = projector->Finish({manual});
    return result.ok() ? std::string("ok") : std::string(result.status().message());
  };
  EXPECT_THAT(manual_error(ManualFaces(2, {4, 200})),
              HasSubstr("manual ROI 2: face 200 is not a face of the mesh (200 faces)"));
  ManualRoi3d inverted = Manual(2, ManualRoi3d::Kind::kBox);
  inverted.box_min_world = {0, 1, 0};
  inverted.box_max_world = {1, 0, 1};
  EXPECT_THAT(manual_error(inverted), HasSubstr("box min y 1 is above box max y 0"));
  ManualRoi3d line = Manual(2, ManualRoi3d::Kind::kPolygon);
  line.polygon_world = {{0, 0, 2}, {1, 0, 2}};
  line.name = "rois3d.json roi 2";
  EXPECT_THAT(manual_error(line), HasSubstr("rois3d.json roi 2: a polygon needs at least 3 vertices"));
  ManualRoi3d bent = Manual(2, ManualRoi3d::Kind::kPolygon);
  bent.polygon_world = {{0, 0, 2}, {1, 0, 2}, {1, 1, 2.5}, {0, 1, 2}};
  EXPECT_THAT(manual_error(bent), HasSubstr("off the polygon's plane"));
  const ManualRoi3d no_id = ManualFaces(0, {1});
  EXPECT_THAT(manual_error(no_id), HasSubstr("roi_id must be a positive ROI id"));
}

}  // namespace
}  // namespace a3d::roi

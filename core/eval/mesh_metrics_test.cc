#include "core/eval/mesh_metrics.h"

#include "core/eval/eval_testing.h"
#include "core/eval/roi3d_metrics.h"
#include "gtest/gtest.h"

namespace a3d {
namespace {

std::unique_ptr<RaycastScene> SceneOf(const TriangleMesh& mesh) {
  return RaycastScene::Create(mesh).value();
}

TEST(MeshMetricsTest, TruthAgainstItselfIsExactAndComplete) {
  const TriangleMesh truth = testing::TestScene();
  const MeshMetrics metrics = ComputeMeshMetrics(truth, truth, *SceneOf(truth)).value();
  EXPECT_EQ(metrics.accuracy_m.count, static_cast<int64_t>(truth.vertices.size()));
  EXPECT_LT(metrics.accuracy_m.max, 1e-6);
  EXPECT_DOUBLE_EQ(metrics.completeness, 1.0);
  // The visible surface: the wall (8 m^2) and two ROI quads (0.25 m^2 each); not the floor.
  EXPECT_NEAR(metrics.reference_area_m2, 8.5, 1e-6);
  EXPECT_NEAR(metrics.completeness_samples, 85000, 10);
}

TEST(MeshMetricsTest, ShiftedWallHasKnownAccuracyAndCompleteness) {
  // The wall alone, reconstructed 1.5 cm in front of itself, then 3 cm: accuracy is the
  // shift; with the 2 cm threshold all of it, then none of it, is complete.
  TriangleMesh wall = testing::TestScene();
  wall.vertices.resize(4);
  wall.faces.resize(2);
  wall.face_roi.resize(2);
  wall.face_visible.resize(2);
  const std::unique_ptr<RaycastScene> wall_scene = SceneOf(wall);
  for (const auto& [shift_m, completeness] : {std::pair{0.015, 1.0}, std::pair{0.03, 0.0}}) {
    SimilarityTransform shift;
    shift.target_from_source.translation = Eigen::Vector3d(0, -shift_m, 0);
    const TriangleMesh reconstructed = TransformMesh(wall, shift);
    MeshMetricsOptions options;
    options.sample_spacing_m = 0.05;
    const MeshMetrics metrics = ComputeMeshMetrics(reconstructed, wall, *wall_scene, options).value();
    EXPECT_NEAR(metrics.accuracy_m.mean, shift_m, 1e-6);
    EXPECT_DOUBLE_EQ(metrics.completeness, completeness);
  }
}

TEST(MeshMetricsTest, RoiFaceCompletenessCountsTheRoiSamplesOnly) {
  // Reconstructed: the wall and ROI 1's quad, not ROI 2's. The visible surface is the wall
  // (8 m^2) and the two ROI quads (0.25 m^2 each).
  const TriangleMesh truth = testing::TestScene();
  TriangleMesh reconstructed = truth;
  reconstructed.faces = {truth.faces[0], truth.faces[1], truth.faces[2], truth.faces[3]};
  reconstructed.face_roi.clear();
  reconstructed.face_visible.clear();
  const MeshMetrics metrics = ComputeMeshMetrics(reconstructed, truth, *SceneOf(truth)).value();
  EXPECT_NEAR(metrics.roi_samples, 5000, 10);
  ASSERT_TRUE(metrics.completeness_roi_faces.has_value());
  // ROI 2's quad lies 1 cm in front of the wall, within the 2 cm threshold of it: covered
  // too. Shift it out of reach and only ROI 1 is.
  EXPECT_DOUBLE_EQ(*metrics.completeness_roi_faces, 1.0);
  TriangleMesh far_roi = truth;
  for (int v = 8; v < 12; ++v) far_roi.vertices[v].y() = 1.9f;
  const MeshMetrics far = ComputeMeshMetrics(reconstructed, far_roi, *SceneOf(far_roi)).value();
  EXPECT_NEAR(*far.completeness_roi_faces, 0.5, 0.01);
  EXPECT_NEAR(far.completeness, 8.25 / 8.5, 0.01);
}

TEST(MeshMetricsTest, OptionsAreValidated) {
  MeshMetricsOptions options;
  options.sample_spacing_m = 0;
  EXPECT_FALSE(options.Validate().ok());
}

TEST(Roi3dOverlapTest, ExactOnTheTrueMesh) {
  const TriangleMesh truth = testing::TestScene();
  const std::vector<double> areas = FaceAreas(truth);
  const FaceTransfer identity = IdentityTransfer(areas);
  // ROI 1 fully, ROI 2 only one of its two (equal) triangles plus a wall triangle of 4 m^2.
  const std::vector<FaceRoiLabel> labels = {{2, 1}, {3, 1}, {3, 1}, {4, 2}, {0, 2}, {6, -1}};
  const Roi3dOverlap overlap = ComputeRoi3dOverlap(labels, identity, truth.face_roi, areas, {1, 2, 9});
  EXPECT_DOUBLE_EQ(*overlap.per_roi.at(1).Iou(), 1.0);
  EXPECT_NEAR(*overlap.per_roi.at(2).Iou(), 0.125 / (4.125 + 0.25 - 0.125), 1e-9);
  EXPECT_FALSE(overlap.per_roi.at(9).Iou().has_value());  // in rois.json, nowhere on the mesh
  EXPECT_NEAR(*overlap.mean_iou, (1.0 + 0.125 / 4.25) / 2.0, 1e-9);
}

TEST(Roi3dOverlapTest, ResultFacesTransferToTheNearestTrueFace) {
  // The result mesh is the scene 5 mm in front of the truth: faces transfer one to one.
  const TriangleMesh truth = testing::TestScene();
  SimilarityTransform shift;
  shift.target_from_source.translation = Eigen::Vector3d(0, -0.004, 0);
  const TriangleMesh result = TransformMesh(truth, shift);
  std::vector<FaceRoiLabel> labels;
  for (int f = 0; f < 8; ++f) labels.push_back({f, -1});
  const FaceTransfer all = TransferFacesToTruth(result, *SceneOf(truth), labels);
  for (int f = 0; f < 8; ++f) EXPECT_EQ(all.true_face[f], f);
  const std::vector<FaceRoiLabel> roi1 = {{2, 1}, {3, 1}};
  const FaceTransfer transfer = TransferFacesToTruth(result, *SceneOf(truth), roi1);
  EXPECT_EQ(transfer.true_face[0], -1);  // not labelled: not looked up
  const Roi3dOverlap overlap = ComputeRoi3dOverlap(roi1, transfer, truth.face_roi,
                                                   FaceAreas(truth), {1, 2});
  EXPECT_NEAR(*overlap.per_roi.at(1).Iou(), 1.0, 1e-6);
  EXPECT_DOUBLE_EQ(*overlap.per_roi.at(2).Iou(), 0.0);
}

}  // namespace
}  // namespace a3d

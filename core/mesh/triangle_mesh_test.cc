#include "core/mesh/triangle_mesh.h"

#include <limits>
#include <random>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace a3d {
namespace {

using ::testing::HasSubstr;

// The unit square [0,1]^2 at z = 0, two counter-clockwise triangles (normal +z).
TriangleMesh UnitSquare() {
  TriangleMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  mesh.faces = {{0, 1, 2}, {0, 2, 3}};
  return mesh;
}

TEST(TriangleMeshTest, UnitSquareHasAreaOne) {
  const TriangleMesh mesh = UnitSquare();
  EXPECT_DOUBLE_EQ(SurfaceArea(mesh), 1.0);
  EXPECT_THAT(FaceAreas(mesh), ::testing::ElementsAre(0.5, 0.5));
}

TEST(TriangleMeshTest, FaceNormalFollowsCounterClockwiseOrder) {
  TriangleMesh mesh = UnitSquare();
  EXPECT_TRUE(FaceNormal(mesh, 0).isApprox(Eigen::Vector3f::UnitZ()));
  mesh.faces.push_back({0, 3, 1});  // clockwise seen from +z
  EXPECT_TRUE(FaceNormal(mesh, 2).isApprox(-Eigen::Vector3f::UnitZ()));
  mesh.faces.push_back({0, 1, 1});  // degenerate
  EXPECT_EQ(FaceNormal(mesh, 3), Eigen::Vector3f::Zero());
}

TEST(TriangleMeshTest, ValidateNamesBadFaceAndAttribute) {
  TriangleMesh mesh = UnitSquare();
  EXPECT_TRUE(ValidateMesh(mesh).ok());
  mesh.faces.push_back({0, 1, 4});
  EXPECT_THAT(std::string(ValidateMesh(mesh).message()),
              HasSubstr("face 2 has vertex index 4, mesh has 4 vertices"));
  mesh = UnitSquare();
  mesh.face_roi = {1};
  EXPECT_THAT(std::string(ValidateMesh(mesh).message()), HasSubstr("face_roi has 1 entries"));
  mesh = UnitSquare();
  mesh.vertex_colors.resize(3);
  EXPECT_THAT(std::string(ValidateMesh(mesh).message()), HasSubstr("vertex_colors"));
}

TEST(TriangleMeshTest, SamplesAreOnTheSurfaceSpreadByAreaAndDeterministic) {
  // Faces of area 0.5 (unit square half) and 1.5 (a large triangle at z = 1).
  TriangleMesh mesh = UnitSquare();
  mesh.faces.pop_back();
  mesh.vertices.insert(mesh.vertices.end(), {{0, 0, 1}, {3, 0, 1}, {0, 1, 1}});
  mesh.faces.push_back({4, 5, 6});
  std::vector<int> faces;
  const std::vector<Eigen::Vector3f> points = SampleSurface(mesh, 0.01, 7, &faces);
  ASSERT_EQ(points.size(), 20000u);  // 2 m^2 / (0.01 m)^2
  ASSERT_EQ(faces.size(), points.size());
  const auto on_face_0 = std::count(faces.begin(), faces.end(), 0);
  EXPECT_NEAR(on_face_0, 5000, 1);  // systematic sampling: floor or ceil of the share
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3f& p = points[i];
    if (faces[i] == 0) {
      EXPECT_TRUE(p.z() == 0 && p.x() >= p.y() && p.x() <= 1 && p.y() >= 0) << p.transpose();
    } else {
      EXPECT_TRUE(p.z() == 1 && p.x() >= 0 && p.y() >= 0 && p.x() / 3 + p.y() <= 1 + 1e-6)
          << p.transpose();
    }
  }
  EXPECT_EQ(SampleSurface(mesh, 0.01, 7, nullptr), points);
  EXPECT_NE(SampleSurface(mesh, 0.01, 8, nullptr), points);
}

TEST(TriangleMeshTest, SamplingDegenerateInputGivesNothing) {
  EXPECT_TRUE(SampleSurface(TriangleMesh(), 0.1, 1, nullptr).empty());
  EXPECT_TRUE(SampleSurface(UnitSquare(), 0, 1, nullptr).empty());
  EXPECT_TRUE(SampleSurface(UnitSquare(), 10, 1, nullptr).empty());  // 1 / 100 rounds to 0
}

// Brute force: the nearest of a dense grid of barycentric points, within the grid step.
TEST(TriangleMeshTest, ClosestPointOnTriangleMatchesDenseSearch) {
  const Eigen::Vector3f a(0, 0, 0), b(2, 0, 0.5f), c(0.3f, 1.5f, -0.2f);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> coordinate(-2, 3);
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector3f p(coordinate(rng), coordinate(rng), coordinate(rng));
    float best = std::numeric_limits<float>::infinity();
    constexpr int kSteps = 200;
    for (int i = 0; i <= kSteps; ++i) {
      for (int j = 0; i + j <= kSteps; ++j) {
        const Eigen::Vector3f q = a + (b - a) * (i / float(kSteps)) + (c - a) * (j / float(kSteps));
        best = std::min(best, (q - p).norm());
      }
    }
    const float exact = (ClosestPointOnTriangle(p, a, b, c) - p).norm();
    EXPECT_LE(exact, best + 1e-5f);
    EXPECT_GE(exact, best - 0.02f);  // the grid step is 0.01 m
  }
}

TEST(TriangleMeshTest, ClosestPointOnDegenerateTriangleIsOnItsEdges) {
  const Eigen::Vector3f a(0, 0, 0), b(1, 0, 0), c(3, 0, 0);
  EXPECT_TRUE(ClosestPointOnTriangle({2, 1, 0}, a, b, c).isApprox(Eigen::Vector3f(2, 0, 0)));
  EXPECT_TRUE(ClosestPointOnTriangle({-1, 0, 0}, a, b, c).isApprox(a));
}

}  // namespace
}  // namespace a3d

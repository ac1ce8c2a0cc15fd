// The saliency kernel on a flat grid of vertices: a Gaussian of the given sigma around each
// fixation hit, weights adding up, nothing beyond the radius, and the heat-map colours.

#include "core/gaze/saliency.h"

#include <cmath>

#include <gtest/gtest.h>

namespace a3d::gaze {
namespace {

// Vertices every 1 cm over a 1 m x 1 m wall at z = 2 (x, y in [0, 1]); no faces needed.
TriangleMesh Wall() {
  TriangleMesh mesh;
  for (int y = 0; y <= 100; ++y) {
    for (int x = 0; x <= 100; ++x) mesh.vertices.emplace_back(0.01f * x, 0.01f * y, 2.0f);
  }
  return mesh;
}

int VertexAt(int x_cm, int y_cm) { return y_cm * 101 + x_cm; }

TEST(Saliency, GaussianAroundEachHitWithinTheRadius) {
  const TriangleMesh mesh = Wall();
  SaliencyOptions options;
  options.sigma_m = 0.05;
  options.radius_sigmas = 3;
  absl::StatusOr<std::vector<double>> saliency =
      AccumulateSaliency(mesh, {{Eigen::Vector3d(0.5, 0.5, 2.0), 2.0}}, options);
  ASSERT_TRUE(saliency.ok()) << saliency.status();
  EXPECT_NEAR((*saliency)[VertexAt(50, 50)], 2.0, 1e-6);
  EXPECT_NEAR((*saliency)[VertexAt(55, 50)], 2.0 * std::exp(-0.5), 1e-5);   // 1 sigma
  EXPECT_NEAR((*saliency)[VertexAt(60, 50)], 2.0 * std::exp(-2.0), 1e-5);   // 2 sigma
  EXPECT_NEAR((*saliency)[VertexAt(53, 54)], 2.0 * std::exp(-0.5), 1e-5);   // 5 cm diagonal
  EXPECT_GT((*saliency)[VertexAt(64, 50)], 0.0);                            // 2.8 sigma
  EXPECT_EQ((*saliency)[VertexAt(66, 50)], 0.0);                            // 3.2 sigma: outside
  EXPECT_EQ((*saliency)[VertexAt(0, 0)], 0.0);
}

TEST(Saliency, HitsAddUpAndAPointOffTheSurfaceWarmsItLess) {
  const TriangleMesh mesh = Wall();
  const SaliencyOptions options;  // sigma 3 cm
  absl::StatusOr<std::vector<double>> two = AccumulateSaliency(
      mesh, {{Eigen::Vector3d(0.2, 0.2, 2.0), 1.0}, {Eigen::Vector3d(0.2, 0.2, 2.0), 0.5}}, options);
  ASSERT_TRUE(two.ok());
  EXPECT_NEAR((*two)[VertexAt(20, 20)], 1.5, 1e-6);
  absl::StatusOr<std::vector<double>> off = AccumulateSaliency(mesh, {{Eigen::Vector3d(0.2, 0.2, 2.03), 1.0}}, options);
  ASSERT_TRUE(off.ok());
  EXPECT_NEAR((*off)[VertexAt(20, 20)], std::exp(-0.5), 1e-5);
}

TEST(Saliency, BadOptionsAndPointsAreNamed) {
  const TriangleMesh mesh = Wall();
  SaliencyOptions zero;
  zero.sigma_m = 0;
  EXPECT_EQ(AccumulateSaliency(mesh, {}, zero).status().code(), absl::StatusCode::kInvalidArgument);
  absl::StatusOr<std::vector<double>> bad = AccumulateSaliency(
      mesh, {{Eigen::Vector3d(0, 0, 2), 1.0}, {Eigen::Vector3d(NAN, 0, 2), 1.0}}, {});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(std::string(bad.status().message()).find("point 1"), std::string::npos) << bad.status();
}

TEST(HeatMapColours, FromDarkBlueToRed) {
  const std::vector<Eigen::Matrix<uint8_t, 3, 1>> colours = HeatMapColours({0.0, 2.0, 4.0, 10.0});
  ASSERT_EQ(colours.size(), 4u);
  EXPECT_EQ(colours[0], (Eigen::Matrix<uint8_t, 3, 1>(0, 0, 96)));
  EXPECT_EQ(colours[1], (Eigen::Matrix<uint8_t, 3, 1>(0, 0, 255)));
  EXPECT_EQ(colours[2], (Eigen::Matrix<uint8_t, 3, 1>(0, 255, 255)));
  EXPECT_EQ(colours[3], (Eigen::Matrix<uint8_t, 3, 1>(255, 0, 0)));
  for (const auto& c : HeatMapColours({0.0, 0.0})) EXPECT_EQ(c, (Eigen::Matrix<uint8_t, 3, 1>(0, 0, 96)));
}

}  // namespace
}  // namespace a3d::gaze

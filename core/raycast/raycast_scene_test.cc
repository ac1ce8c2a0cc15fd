#include "core/raycast/raycast_scene.h"

#include <random>
#include <thread>

#include <Eigen/Geometry>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace a3d {
namespace {

using ::testing::HasSubstr;

// The unit cube [0, 1]^3, 12 outward-facing triangles; faces 0-1 are the bottom (z = 0),
// 2-3 the top (z = 1), 4-5 y = 0, 6-7 y = 1, 8-9 x = 0, 10-11 x = 1.
TriangleMesh UnitCube() {
  TriangleMesh mesh;
  for (int i = 0; i < 8; ++i) mesh.vertices.emplace_back(i & 1, (i >> 1) & 1, (i >> 2) & 1);
  mesh.faces = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  return mesh;
}

std::unique_ptr<RaycastScene> MakeScene(const TriangleMesh& mesh) {
  absl::StatusOr<std::unique_ptr<RaycastScene>> scene = RaycastScene::Create(mesh);
  EXPECT_TRUE(scene.ok()) << scene.status();
  return scene.ok() ? std::move(*scene) : nullptr;
}

Eigen::Vector3f PointOfHit(const TriangleMesh& mesh, const RayHit& hit) {
  const Eigen::Vector3i& f = mesh.faces[hit.face_id];
  const Eigen::Vector2f& uv = hit.barycentric_uv;
  return (1 - uv.x() - uv.y()) * mesh.vertices[f[0]] + uv.x() * mesh.vertices[f[1]] +
         uv.y() * mesh.vertices[f[2]];
}

// Moller-Trumbore in double: the reference for the random-ray test.
double BruteForceDistance(const TriangleMesh& mesh, const Eigen::Vector3d& origin,
                          const Eigen::Vector3d& direction, int* face_id) {
  double best = std::numeric_limits<double>::infinity();
  *face_id = -1;
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const Eigen::Vector3d a = mesh.vertices[mesh.faces[f][0]].cast<double>();
    const Eigen::Vector3d e1 = mesh.vertices[mesh.faces[f][1]].cast<double>() - a;
    const Eigen::Vector3d e2 = mesh.vertices[mesh.faces[f][2]].cast<double>() - a;
    const Eigen::Vector3d p = direction.cross(e2);
    const double det = e1.dot(p);
    if (std::abs(det) < 1e-12) continue;
    const Eigen::Vector3d s = origin - a;
    const double u = s.dot(p) / det;
    const Eigen::Vector3d q = s.cross(e1);
    const double v = direction.dot(q) / det;
    const double t = e2.dot(q) / det;
    if (u >= 0 && v >= 0 && u + v <= 1 && t >= 0 && t < best) {
      best = t;
      *face_id = static_cast<int>(f);
    }
  }
  return best;
}

// The unit cube plus `count` random triangles in [-1, 2]^3.
TriangleMesh CubeAndRandomTriangles(int count, uint32_t seed) {
  TriangleMesh mesh = UnitCube();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> coordinate(-1, 2), offset(-0.4f, 0.4f);
  for (int t = 0; t < count; ++t) {
    const Eigen::Vector3f centre(coordinate(rng), coordinate(rng), coordinate(rng));
    const int first = static_cast<int>(mesh.vertices.size());
    for (int corner = 0; corner < 3; ++corner) {
      mesh.vertices.push_back(centre + Eigen::Vector3f(offset(rng), offset(rng), offset(rng)));
    }
    mesh.faces.emplace_back(first, first + 1, first + 2);
  }
  return mesh;
}

struct Rays {
  std::vector<Eigen::Vector3f> origins, directions;
};

// Origins in [-2, 3]^3, aimed at random points of [-1, 2]^3 (not unit length).
Rays RandomRays(int count, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> coordinate(-2, 3), target(-1, 2);
  Rays rays;
  for (int i = 0; i < count; ++i) {
    rays.origins.emplace_back(coordinate(rng), coordinate(rng), coordinate(rng));
    const Eigen::Vector3f aim(target(rng), target(rng), target(rng));
    rays.directions.push_back(aim - rays.origins.back());
  }
  return rays;
}

TEST(RaycastSceneTest, CubeFacesAreOutward) {
  const TriangleMesh cube = UnitCube();
  for (int f = 0; f < 12; ++f) {
    const Eigen::Vector3i& face = cube.faces[f];
    const Eigen::Vector3f centroid =
        (cube.vertices[face[0]] + cube.vertices[face[1]] + cube.vertices[face[2]]) / 3;
    EXPECT_GT(FaceNormal(cube, f).dot(centroid - Eigen::Vector3f::Constant(0.5f)), 0) << f;
  }
}

TEST(RaycastSceneTest, RayHitsCubeAtKnownDistanceAndFace) {
  const TriangleMesh cube = UnitCube();
  const auto scene = MakeScene(cube);
  ASSERT_NE(scene, nullptr);
  const RayHit hit = scene->Cast({0.25f, 0.5f, -2}, {0, 0, 5});  // direction need not be unit
  ASSERT_TRUE(hit.hit());
  EXPECT_NEAR(hit.distance_m, 2.0f, 1e-6f);
  EXPECT_THAT(hit.face_id, ::testing::AnyOf(0, 1));
  EXPECT_TRUE(PointOfHit(cube, hit).isApprox(Eigen::Vector3f(0.25f, 0.5f, 0), 1e-6f));

  const RayHit side = scene->Cast({3, 0.2f, 0.7f}, {-1, 0, 0});
  EXPECT_NEAR(side.distance_m, 2.0f, 1e-6f);
  EXPECT_THAT(side.face_id, ::testing::AnyOf(10, 11));
}

TEST(RaycastSceneTest, RangeLimitsAndMisses) {
  const auto scene = MakeScene(UnitCube());
  ASSERT_NE(scene, nullptr);
  EXPECT_FALSE(scene->Cast({0.5f, 0.5f, -2}, {0, 0, 1}, 0, 1.5f).hit());
  const RayHit far = scene->Cast({0.5f, 0.5f, -2}, {0, 0, 1}, 2.5f);
  EXPECT_NEAR(far.distance_m, 3.0f, 1e-6f);  // the top face, from inside
  EXPECT_THAT(far.face_id, ::testing::AnyOf(2, 3));
  EXPECT_FALSE(scene->Cast({0.5f, 0.5f, -2}, {0, 0, -1}).hit());
  EXPECT_FALSE(scene->Cast({0.5f, 0.5f, -2}, {0, 0, 0}).hit());
}

TEST(RaycastSceneTest, Occlusion) {
  const auto scene = MakeScene(UnitCube());
  ASSERT_NE(scene, nullptr);
  EXPECT_FALSE(scene->Occluded({0.5f, 0.5f, -1}, {0, 0, 1}, 0.5f));
  EXPECT_TRUE(scene->Occluded({0.5f, 0.5f, -1}, {0, 0, 1}, 1.5f));
  EXPECT_FALSE(scene->Occluded({0.5f, 0.5f, -1}, {0, 1, 0}, 100));
}

TEST(RaycastSceneTest, ClosestPointToOutsideAndInsidePoints) {
  const auto scene = MakeScene(UnitCube());
  ASSERT_NE(scene, nullptr);
  const ClosestPoint side = scene->Closest({2, 0.5f, 0.25f});
  ASSERT_TRUE(side.found());
  EXPECT_TRUE(side.p_world.isApprox(Eigen::Vector3f(1, 0.5f, 0.25f), 1e-6f));
  EXPECT_NEAR(side.distance_m, 1.0f, 1e-6f);
  EXPECT_THAT(side.face_id, ::testing::AnyOf(10, 11));

  const ClosestPoint corner = scene->Closest({2, 2, 2});
  EXPECT_TRUE(corner.p_world.isApprox(Eigen::Vector3f(1, 1, 1), 1e-6f));
  EXPECT_NEAR(corner.distance_m, std::sqrt(3.0f), 1e-6f);

  const ClosestPoint inside = scene->Closest({0.5f, 0.4f, 0.1f});
  EXPECT_NEAR(inside.distance_m, 0.1f, 1e-6f);
  EXPECT_THAT(inside.face_id, ::testing::AnyOf(0, 1));

  EXPECT_FALSE(scene->Closest({2, 0.5f, 0.5f}, 0.5f).found());
}

TEST(RaycastSceneTest, RejectsBadIndicesAndAcceptsEmptyMesh) {
  TriangleMesh mesh = UnitCube();
  mesh.faces[4][2] = 8;
  const auto bad = RaycastScene::Create(mesh);
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(bad.status().message()), HasSubstr("face 4 has vertex index 8"));

  const auto empty = MakeScene(TriangleMesh());
  ASSERT_NE(empty, nullptr);
  EXPECT_FALSE(empty->Cast({0, 0, 0}, {0, 0, 1}).hit());
  EXPECT_FALSE(empty->Closest({0, 0, 0}).found());
  std::vector<RayHit> hits;
  empty->CastBatch({{0, 0, 0}}, {{1, 0, 0}}, &hits);
  ASSERT_EQ(hits.size(), 1u);
  EXPECT_FALSE(hits[0].hit());
}

// Rays aimed at the shared edge of two triangles from many origins never slip through.
TEST(RaycastSceneTest, SharedEdgesAreWatertight) {
  TriangleMesh quad;
  quad.vertices = {{-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0}};
  quad.faces = {{0, 1, 2}, {0, 2, 3}};
  const auto scene = MakeScene(quad);
  ASSERT_NE(scene, nullptr);
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> along(-0.99f, 0.99f), spread(-3, 3);
  std::vector<Eigen::Vector3f> origins, directions;
  for (int i = 0; i < 20000; ++i) {
    const float t = along(rng);
    origins.emplace_back(spread(rng), spread(rng), 1 + std::abs(spread(rng)));
    directions.push_back(Eigen::Vector3f(t, t, 0) - origins.back());
  }
  std::vector<RayHit> hits;
  scene->CastBatch(origins, directions, &hits);
  int misses = 0;
  for (const RayHit& hit : hits) misses += !hit.hit();
  EXPECT_EQ(misses, 0);
}

TEST(RaycastSceneTest, RandomRaysMatchBruteForce) {
  const TriangleMesh mesh = CubeAndRandomTriangles(60, 5);
  const auto scene = MakeScene(mesh);
  ASSERT_NE(scene, nullptr);
  const Rays rays = RandomRays(100000, 6);
  std::vector<RayHit> hits;
  scene->CastBatch(rays.origins, rays.directions, &hits);
  ASSERT_EQ(hits.size(), rays.origins.size());
  int hit_count = 0, disagreements = 0;
  for (size_t i = 0; i < hits.size(); ++i) {
    int face = -1;
    const double reference = BruteForceDistance(mesh, rays.origins[i].cast<double>(),
                                                rays.directions[i].cast<double>().normalized(), &face);
    hit_count += face >= 0;
    // A ray grazing a shared edge may legitimately pick either face (or, in float, slip
    // through a hair-wide gap): those are counted, everything else must agree exactly.
    if (hits[i].hit() != (face >= 0) || (face >= 0 && std::abs(hits[i].distance_m - reference) > 1e-4)) {
      ++disagreements;
    }
  }
  EXPECT_GT(hit_count, 30000);
  EXPECT_LE(disagreements, 10) << "of " << hits.size() << " rays, " << hit_count << " hits";
  // Single rays and packets give the same answers.
  for (size_t i = 0; i < 2000; ++i) {
    const RayHit single = scene->Cast(rays.origins[i], rays.directions[i]);
    EXPECT_EQ(single.face_id, hits[i].face_id);
    EXPECT_FLOAT_EQ(single.distance_m, hits[i].distance_m);
  }
}

TEST(RaycastSceneTest, ClosestMatchesBruteForce) {
  const TriangleMesh mesh = CubeAndRandomTriangles(60, 7);
  const auto scene = MakeScene(mesh);
  ASSERT_NE(scene, nullptr);
  std::mt19937 rng(8);
  std::uniform_real_distribution<float> coordinate(-2, 3);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3f p(coordinate(rng), coordinate(rng), coordinate(rng));
    float best = std::numeric_limits<float>::infinity();
    for (const Eigen::Vector3i& f : mesh.faces) {
      const Eigen::Vector3f q =
          ClosestPointOnTriangle(p, mesh.vertices[f[0]], mesh.vertices[f[1]], mesh.vertices[f[2]]);
      best = std::min(best, (q - p).norm());
    }
    const ClosestPoint closest = scene->Closest(p);
    ASSERT_TRUE(closest.found());
    EXPECT_FLOAT_EQ(closest.distance_m, best);
    EXPECT_NEAR((closest.p_world - p).norm(), best, 1e-5f);
  }
}

TEST(RaycastSceneTest, ConcurrentBatchesAgree) {
  const auto scene = MakeScene(CubeAndRandomTriangles(60, 9));
  ASSERT_NE(scene, nullptr);
  const Rays rays = RandomRays(20000, 10);
  std::vector<RayHit> expected;
  scene->CastBatch(rays.origins, rays.directions, &expected);
  std::vector<std::vector<RayHit>> results(4);
  std::vector<std::thread> threads;
  for (auto& result : results) {
    threads.emplace_back([&] { scene->CastBatch(rays.origins, rays.directions, &result); });
  }
  for (std::thread& thread : threads) thread.join();
  for (const auto& result : results) {
    ASSERT_EQ(result.size(), expected.size());
    for (size_t i = 0; i < expected.size(); ++i) {
      ASSERT_EQ(result[i].face_id, expected[i].face_id) << i;
      ASSERT_EQ(result[i].distance_m, expected[i].distance_m) << i;
    }
  }
}

}  // namespace
}  // namespace a3d

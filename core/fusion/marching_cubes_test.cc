#include "core/fusion/marching_cubes.h"

#include <algorithm>
#include <iostream>
#include <map>
#include <random>
#include <set>
#include <vector>

#include "core/fusion/block_store.h"
#include "core/fusion/fusion_testing.h"
#include "core/fusion/marching_cubes_tables.h"
#include "core/fusion/tsdf_volume.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d::fusion {
namespace {

using internal::CubeCaseFor;
using internal::kEdgeCorners;

TEST(MarchingCubesTablesTest, EachCaseCutsExactlyTheEdgesWhoseCornersDiffer) {
  for (int index = 0; index < 256; ++index) {
    std::set<int> expected, used;
    for (int e = 0; e < 12; ++e) {
      if (((index >> kEdgeCorners[e][0]) & 1) != ((index >> kEdgeCorners[e][1]) & 1)) expected.insert(e);
    }
    const internal::CubeCase& cube = CubeCaseFor(index);
    for (int t = 0; t < cube.num_triangles; ++t) {
      const int8_t* tri = &cube.edges[3 * t];
      EXPECT_TRUE(tri[0] != tri[1] && tri[1] != tri[2] && tri[0] != tri[2]) << "case " << index;
      used.insert(tri, tri + 3);
    }
    EXPECT_EQ(used, expected) << "case " << index;
    EXPECT_LE(cube.num_triangles, 5);
  }
}

// Blocks held in memory, for MarchBlocks without a volume.
class MapSource final : public internal::BlockSource {
 public:
  explicit MapSource(int block_voxels) : n_(block_voxels) {}
  std::vector<TsdfVoxel>& Block(const BlockIndex& index) {
    std::vector<TsdfVoxel>& voxels = blocks_[index];
    voxels.resize(n_ * n_ * n_);
    return voxels;
  }
  absl::StatusOr<const TsdfVoxel*> Get(const BlockIndex& index) override {
    EXPECT_FALSE(released_ && !internal::BlockIndexZyxLess()(*released_, index))
        << "block " << index.transpose() << " asked for after its release";
    auto it = blocks_.find(index);
    return it == blocks_.end() ? nullptr : it->second.data();
  }
  void ReleaseUpTo(const BlockIndex& index) override { released_ = index; }
  // The blocks for a new walk, in (z, y, x) order.
  std::vector<BlockIndex> SortedBlocks() {
    released_.reset();
    std::vector<BlockIndex> keys;
    for (const auto& [index, voxels] : blocks_) keys.push_back(index);
    return keys;  // the map is already in (z, y, x) order
  }

 private:
  const int n_;
  std::map<BlockIndex, std::vector<TsdfVoxel>, internal::BlockIndexZyxLess> blocks_;
  std::optional<BlockIndex> released_;
};

// A field over blocks^3 blocks of n^3 voxels, from f(global voxel index).
template <typename Field>
MapSource MakeField(int n, int blocks, Field field) {
  MapSource source(n);
  for (int bz = 0; bz < blocks; ++bz) {
    for (int by = 0; by < blocks; ++by) {
      for (int bx = 0; bx < blocks; ++bx) {
        std::vector<TsdfVoxel>& voxels = source.Block({bx, by, bz});
        for (int z = 0; z < n; ++z) {
          for (int y = 0; y < n; ++y) {
            for (int x = 0; x < n; ++x) {
              TsdfVoxel& v = voxels[(z * n + y) * n + x];
              v.tsdf = field(Eigen::Vector3i(bx * n + x, by * n + y, bz * n + z));
              v.weight = 1;
              v.rgb = {static_cast<uint8_t>(10 * x), 0, 0};
            }
          }
        }
      }
    }
  }
  return source;
}

TEST(MarchBlocksTest, RandomFieldAcrossManyBlocksGivesAClosedConsistentSurface) {
  // Random signs exercise all 256 cases, the ambiguous ones included, on both sides of
  // many block seams (4^3 blocks); the outer layer is outside, so the surface must close.
  const int n = 4, blocks = 4, size = n * blocks;
  std::mt19937 random(7);
  std::uniform_real_distribution<float> uniform(-1, 1);
  MapSource source = MakeField(n, blocks, [&](const Eigen::Vector3i& v) {
    const bool border = (v.array() == 0).any() || (v.array() == size - 1).any();
    const float value = uniform(random);
    return border ? std::abs(value) + 0.01f : value;
  });
  internal::MarchingCubesParams params;
  params.block_voxels = n;
  absl::StatusOr<TriangleMesh> mesh = internal::MarchBlocks(source.SortedBlocks(), source, params);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  EXPECT_GT(mesh->faces.size(), 3000u);
  EXPECT_EQ(testing::CountBoundaryEdges(*mesh), 0);
  EXPECT_EQ(testing::CountRepeatedDirectedEdges(*mesh), 0);
  EXPECT_EQ(testing::CountDuplicateVertices(*mesh), 0);
  EXPECT_EQ(mesh->vertex_colors.size(), mesh->vertices.size());
}

TEST(MarchBlocksTest, SignedDistanceOfASphereGivesOutwardFacesOnTheSphere) {
  const int n = 8, blocks = 3;
  const double voxel = 0.01, radius = 0.07;
  const Eigen::Vector3d centre(0.1234, 0.1189, 0.1203);
  MapSource source = MakeField(n, blocks, [&](const Eigen::Vector3i& v) {
    const Eigen::Vector3d p = (v.cast<double>().array() + 0.5).matrix() * voxel;
    return static_cast<float>(std::clamp(((p - centre).norm() - radius) / 0.04, -1.0, 1.0));
  });
  internal::MarchingCubesParams params;
  params.block_voxels = n;
  params.voxel_size_m = voxel;
  absl::StatusOr<TriangleMesh> mesh = internal::MarchBlocks(source.SortedBlocks(), source, params);
  ASSERT_TRUE(mesh.ok());
  ASSERT_GT(mesh->faces.size(), 500u);
  EXPECT_EQ(testing::CountBoundaryEdges(*mesh), 0);
  for (const Eigen::Vector3f& v : mesh->vertices) {
    // Linear interpolation of an exact distance: within a small fraction of a voxel.
    ASSERT_NEAR((v.cast<double>() - centre).norm(), radius, 0.1 * voxel);
  }
  for (size_t f = 0; f < mesh->faces.size(); ++f) {
    const Eigen::Vector3i& face = mesh->faces[f];
    const Eigen::Vector3f centroid = (mesh->vertices[face[0]] + mesh->vertices[face[1]] + mesh->vertices[face[2]]) / 3;
    ASSERT_GT(FaceNormal(*mesh, static_cast<int>(f)).dot((centroid.cast<double>() - centre).normalized().cast<float>()), 0.5f) << f;
  }
}

TEST(MarchBlocksTest, CubesWithAnUnobservedCornerAreSkipped) {
  const int n = 4;
  MapSource source = MakeField(n, 2, [](const Eigen::Vector3i& v) { return v.x() < 3 ? -0.5f : 0.5f; });
  internal::MarchingCubesParams params;
  params.block_voxels = n;
  absl::StatusOr<TriangleMesh> all = internal::MarchBlocks(source.SortedBlocks(), source, params);
  ASSERT_TRUE(all.ok());
  // The plane x = 3 voxels crosses 7 x 7 cubes, two triangles each.
  EXPECT_EQ(all->faces.size(), 2u * 7 * 7);
  source.Block({0, 0, 0})[0].weight = 0;  // voxel (0, 0, 0): no crossing cube uses it
  source.Block({0, 1, 0})[3].weight = 0;  // voxel (3, 4, 0): two crossing cubes use it
  params.min_weight = 0;
  absl::StatusOr<TriangleMesh> holed = internal::MarchBlocks(source.SortedBlocks(), source, params);
  ASSERT_TRUE(holed.ok());
  EXPECT_EQ(holed->faces.size(), 2u * 7 * 7 - 2 * 2);
  params.min_weight = 1;  // every voxel has weight 1: nothing passes
  EXPECT_TRUE(internal::MarchBlocks(source.SortedBlocks(), source, params)->faces.empty());
}

// Integrates a sphere seen from `views` directions all around.
std::unique_ptr<TsdfVolume> IntegrateSphere(const Camera& camera, int views, const Eigen::Vector3d& centre,
                                            double radius, const TsdfOptions& options = {}) {
  auto volume = TsdfVolume::Create(options);
  EXPECT_TRUE(volume.ok());
  for (const Eigen::Vector3d& direction : testing::SphereDirections(views)) {
    const Rigid3d pose = testing::LookAt(centre + 1.0 * direction, centre);
    const features::DepthImage depth = testing::RenderSphere(camera, pose, centre, radius);
    EXPECT_TRUE((*volume)->Integrate(depth, nullptr, camera, pose).ok());
  }
  return std::move(*volume);
}

struct SphereCheck {
  double max_radial_error_m = 0;
  double p99_radial_error_m = 0;
  double outward_fraction = 0;
};

SphereCheck CheckSphere(const TriangleMesh& mesh, const Eigen::Vector3d& centre, double radius) {
  SphereCheck check;
  std::vector<double> errors;
  for (const Eigen::Vector3f& v : mesh.vertices) errors.push_back(std::abs((v.cast<double>() - centre).norm() - radius));
  std::sort(errors.begin(), errors.end());
  check.max_radial_error_m = errors.back();
  check.p99_radial_error_m = errors[errors.size() * 99 / 100];
  int outward = 0;
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const Eigen::Vector3i& face = mesh.faces[f];
    const Eigen::Vector3d centroid = ((mesh.vertices[face[0]] + mesh.vertices[face[1]] + mesh.vertices[face[2]]) / 3).cast<double>();
    if (FaceNormal(mesh, static_cast<int>(f)).cast<double>().dot(centroid - centre) > 0) ++outward;
  }
  check.outward_fraction = static_cast<double>(outward) / mesh.faces.size();
  std::cout << "sphere mesh: " << mesh.vertices.size() << " vertices, radial error max " << check.max_radial_error_m
            << " m, 99% " << check.p99_radial_error_m << " m, median " << errors[errors.size() / 2]
            << " m; outward faces " << check.outward_fraction << "\n";
  return check;
}

TEST(TsdfVolumeMeshTest, SphereFromAllAroundIsClosedWithoutDuplicates) {
  const Eigen::Vector3d centre(0.013, -0.021, 0.034);  // off the block grid
  const double radius = 0.3;
  std::unique_ptr<TsdfVolume> volume = IntegrateSphere(Camera::Pinhole(320, 240, 280, 280, 159.5, 119.5), 20, centre, radius);
  absl::StatusOr<TriangleMesh> mesh = volume->ExtractMesh();
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  // About 4 pi r^2 / voxel^2 * 2 faces; the sphere spans 8 blocks across.
  EXPECT_GT(mesh->faces.size(), 15000u);
  EXPECT_GT(volume->stats().blocks, 300);
  EXPECT_EQ(testing::CountBoundaryEdges(*mesh), 0);
  EXPECT_EQ(testing::CountRepeatedDirectedEdges(*mesh), 0);
  EXPECT_EQ(testing::CountDuplicateVertices(*mesh), 0);
  const SphereCheck check = CheckSphere(*mesh, centre, radius);
  EXPECT_LT(check.max_radial_error_m, 0.5 * 0.01);
  EXPECT_LT(check.p99_radial_error_m, 0.3 * 0.01);
  EXPECT_GT(check.outward_fraction, 0.99);
}

// The sphere fused by `camera` from all round: closed, on the sphere within the given
// errors (in 1 cm voxels), faces outward.
void ExpectClosedSphere(const Camera& camera, double max_error_voxels, double p99_error_voxels) {
  const Eigen::Vector3d centre(0.0, 0.0, 0.0);
  std::unique_ptr<TsdfVolume> volume = IntegrateSphere(camera, 20, centre, 0.3);
  absl::StatusOr<TriangleMesh> mesh = volume->ExtractMesh();
  ASSERT_TRUE(mesh.ok());
  EXPECT_EQ(testing::CountBoundaryEdges(*mesh), 0);
  const SphereCheck check = CheckSphere(*mesh, centre, 0.3);
  EXPECT_LT(check.max_radial_error_m, max_error_voxels * 0.01);
  EXPECT_LT(check.p99_radial_error_m, p99_error_voxels * 0.01);
  EXPECT_GT(check.outward_fraction, 0.99);
}

TEST(TsdfVolumeMeshTest, NegativeFocalLengthYOfIclIsHandled) {
  ExpectClosedSphere(Camera::Pinhole(320, 240, 280, -280, 159.5, 119.5), 0.5, 0.3);
}

TEST(TsdfVolumeMeshTest, DistortedCameraUsesItsProjection) {
  Camera camera = testing::SmallCamera(140);
  camera.model = CameraModelType::kOpenCvRadTan;
  camera.distortion = {-0.2, 0.05, 0.001, -0.001};
  // Quantisation by the nearest pixel leaves a few grazing-view vertices a little further.
  ExpectClosedSphere(camera, 0.7, 0.4);
}

TEST(TsdfVolumeMeshTest, ExtractionFromSwappedOutBlocksIsTheSame) {
  a3d::testing::TempDir dir;
  TsdfOptions options;
  options.swap_dir = dir / "swap";
  std::unique_ptr<TsdfVolume> volume = IntegrateSphere(testing::SmallCamera(140), 8, {0, 0, 0}, 0.3, options);
  absl::StatusOr<TriangleMesh> resident = volume->ExtractMesh();
  ASSERT_TRUE(volume->SwapOutAll().ok());
  absl::StatusOr<TriangleMesh> swapped = volume->ExtractMesh();
  ASSERT_TRUE(resident.ok() && swapped.ok()) << swapped.status();
  EXPECT_EQ(swapped->vertices, resident->vertices);
  EXPECT_EQ(swapped->faces, resident->faces);
  const TsdfStats stats = volume->stats();
  EXPECT_EQ(stats.resident_blocks, 0);
  EXPECT_EQ(stats.blocks_read, stats.blocks);  // each block read once
}

TEST(RemoveSmallComponentsTest, KeepsTheBigComponentAndRemapsIndices) {
  TriangleMesh mesh;
  // A tiny triangle first (vertices 0-2), then a 4-face fan (vertices 3-8), then an unused vertex.
  for (int i = 0; i < 10; ++i) {
    mesh.vertices.emplace_back(static_cast<float>(i), 0, 0);
    mesh.vertex_colors.emplace_back(static_cast<uint8_t>(i), 0, 0);
  }
  mesh.faces = {{0, 1, 2}, {3, 4, 5}, {3, 5, 6}, {3, 6, 7}, {3, 7, 8}};
  mesh.face_roi = {1, 2, 3, 4, 5};
  const TriangleMesh big = RemoveSmallComponents(mesh, 2);
  ASSERT_EQ(big.vertices.size(), 6u);
  ASSERT_EQ(big.faces.size(), 4u);
  ASSERT_EQ(big.vertex_colors.size(), 6u);
  for (size_t f = 0; f < big.faces.size(); ++f) {
    for (int c = 0; c < 3; ++c) {
      // Same positions and colours as before the remapping.
      EXPECT_EQ(big.vertices[big.faces[f][c]], mesh.vertices[mesh.faces[f + 1][c]]);
      EXPECT_EQ(big.vertex_colors[big.faces[f][c]], mesh.vertex_colors[mesh.faces[f + 1][c]]);
    }
  }
  EXPECT_EQ(big.faces[0], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(big.face_roi, (std::vector<int>{2, 3, 4, 5}));
  EXPECT_TRUE(ValidateMesh(big).ok());
  // min_faces 1 keeps both components but still drops the unused vertex.
  EXPECT_EQ(RemoveSmallComponents(mesh, 1).vertices.size(), 9u);
  EXPECT_TRUE(RemoveSmallComponents(mesh, 5).faces.empty());
}

TEST(RemoveSmallComponentsTest, ExtractionOptionDropsFragments) {
  // A sphere and a small box fragment far away: min_component_faces keeps the sphere only.
  std::unique_ptr<TsdfVolume> volume = IntegrateSphere(testing::SmallCamera(140), 8, {0, 0, 0}, 0.3);
  const Rigid3d pose = testing::LookAt({3, 0, 0}, {4, 0, 0});
  const features::DepthImage speck = testing::RenderSphere(testing::SmallCamera(140), pose, {4, 0, 0}, 0.03);
  ASSERT_TRUE(volume->Integrate(speck, nullptr, testing::SmallCamera(140), pose).ok());
  absl::StatusOr<TriangleMesh> all = volume->ExtractMesh();
  MeshExtractionOptions options;
  options.min_component_faces = 1000;
  absl::StatusOr<TriangleMesh> kept = volume->ExtractMesh(options);
  ASSERT_TRUE(all.ok() && kept.ok());
  EXPECT_LT(kept->faces.size(), all->faces.size());
  for (const Eigen::Vector3f& v : kept->vertices) ASSERT_LT(v.norm(), 0.4f);
  bool has_speck = false;
  for (const Eigen::Vector3f& v : all->vertices) has_speck = has_speck || v.x() > 3.5f;
  EXPECT_TRUE(has_speck);
}

}  // namespace
}  // namespace a3d::fusion

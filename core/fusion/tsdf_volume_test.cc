#include "core/fusion/tsdf_volume.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <string>
#include <vector>

#include "core/fusion/fusion_testing.h"
#include "core/fusion/tsdf_integrator.h"
#include "core/util/file_io.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d::fusion {
namespace {

using ::testing::HasSubstr;
using testing::RenderPlane;
using testing::SmallCamera;

std::unique_ptr<TsdfVolume> MakeVolume(const TsdfOptions& options = {}) {
  absl::StatusOr<std::unique_ptr<TsdfVolume>> volume = TsdfVolume::Create(options);
  EXPECT_TRUE(volume.ok()) << volume.status();
  return volume.ok() ? std::move(*volume) : nullptr;
}

TsdfVoxel VoxelOrDie(TsdfVolume& volume, const Eigen::Vector3i& index) {
  absl::StatusOr<std::optional<TsdfVoxel>> voxel = volume.VoxelAt(index);
  EXPECT_TRUE(voxel.ok()) << voxel.status();
  EXPECT_TRUE(voxel.ok() && voxel->has_value()) << "voxel " << index.transpose() << " not allocated";
  return voxel.ok() && voxel->has_value() ? **voxel : TsdfVoxel{};
}

// A camera at the origin looking along +z at the plane z = depth_m.
features::DepthImage FrontoParallelPlane(double depth_m) {
  return RenderPlane(SmallCamera(), Rigid3d::Identity(), Eigen::Vector3d::UnitZ(), depth_m);
}

TEST(TsdfOptionsTest, DefaultsAreValid) { EXPECT_TRUE(TsdfOptions().Validate().ok()); }

TEST(TsdfOptionsTest, ValidateNamesTheBadOption) {
  const std::vector<std::pair<std::string, std::function<void(TsdfOptions&)>>> cases = {
      {"voxel_size_m", [](TsdfOptions& o) { o.voxel_size_m = 0; }},
      {"voxel_size_m", [](TsdfOptions& o) { o.voxel_size_m = std::nan(""); }},
      {"truncation_m", [](TsdfOptions& o) { o.truncation_m = 0.015; }},  // < 2 voxels
      {"block_voxels", [](TsdfOptions& o) { o.block_voxels = 3; }},
      {"block_voxels", [](TsdfOptions& o) { o.block_voxels = 33; }},
      {"min_depth_m", [](TsdfOptions& o) { o.min_depth_m = -0.1; }},
      {"max_depth_m", [](TsdfOptions& o) { o.max_depth_m = 0.1; }},  // below min_depth_m
      {"max_weight", [](TsdfOptions& o) { o.max_weight = 0; }},
      {"noise_a_m", [](TsdfOptions& o) { o.noise_a_m = 0; }},
      {"noise_b_m", [](TsdfOptions& o) { o.noise_b_m = -0.001; }},
      {"threads", [](TsdfOptions& o) { o.threads = 0; }},
      {"memory_budget_bytes", [](TsdfOptions& o) { o.memory_budget_bytes = -1; }},
      {"swap_dir", [](TsdfOptions& o) { o.memory_budget_bytes = 1 << 20; }},
  };
  for (const auto& [name, mutate] : cases) {
    TsdfOptions options;
    mutate(options);
    const absl::Status status = options.Validate();
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << name;
    EXPECT_THAT(status.message(), HasSubstr(name));
    EXPECT_EQ(TsdfVolume::Create(options).status().code(), absl::StatusCode::kInvalidArgument) << name;
  }
}

// Expected voxel of the plane z = depth seen along the optical axis: projective distance
// d - z, truncated; untouched (weight 0) more than one truncation behind the surface.
void ExpectPlaneVoxels(TsdfVolume& volume, double depth_m, float expected_weight) {
  const double voxel = 0.01, truncation = 0.04;
  int checked = 0, observed = 0;
  for (int k = 96; k < 112; ++k) {  // blocks 12 and 13 along z: the band around 1.01 m
    for (int j = -20; j < 20; j += 3) {
      for (int i = -20; i < 20; i += 3) {
        const TsdfVoxel v = VoxelOrDie(volume, {i, j, k});
        const double sdf = depth_m - (k + 0.5) * voxel;
        ++checked;
        if (sdf < -truncation) {
          EXPECT_EQ(v.weight, 0.0f) << i << " " << j << " " << k;
          EXPECT_EQ(v.tsdf, 1.0f);
          continue;
        }
        ++observed;
        EXPECT_EQ(v.weight, expected_weight) << i << " " << j << " " << k;
        EXPECT_NEAR(v.tsdf, std::min(1.0, sdf / truncation), 1e-5) << i << " " << j << " " << k;
      }
    }
  }
  EXPECT_GT(observed, checked / 2);
  EXPECT_LT(observed, checked);
}

TEST(TsdfVolumeTest, FrontoParallelPlaneGivesProjectiveDistance) {
  std::unique_ptr<TsdfVolume> volume = MakeVolume();
  const features::DepthImage depth = FrontoParallelPlane(1.01);
  // Every pixel sees depth 1.01 m, so every observation weighs the same.
  const TsdfOptions defaults;
  const float weight = internal::DepthNoiseWeight(1.01f, static_cast<float>(defaults.noise_a_m),
                                                  static_cast<float>(defaults.noise_b_m));
  ASSERT_TRUE(volume->Integrate(depth, nullptr, SmallCamera(), Rigid3d::Identity()).ok());
  ExpectPlaneVoxels(*volume, 1.01, weight);
  // Only the band is allocated: nothing a block in front of it or two blocks behind.
  EXPECT_FALSE(volume->VoxelAt({0, 0, 95})->has_value());
  EXPECT_FALSE(volume->VoxelAt({0, 0, 112})->has_value());
  ASSERT_TRUE(volume->Integrate(depth, nullptr, SmallCamera(), Rigid3d::Identity()).ok());
  ExpectPlaneVoxels(*volume, 1.01, weight + weight);
  const TsdfStats stats = volume->stats();
  EXPECT_EQ(stats.integrated_frames, 2);
  EXPECT_EQ(stats.blocks, stats.resident_blocks);
  EXPECT_EQ(stats.resident_bytes, stats.blocks * 512 * static_cast<int64_t>(sizeof(TsdfVoxel)));
  // The plane at 1.01 m fills the 160x120 view of +-0.8 x +-0.6 m: 20 x 15 blocks, 2 deep.
  EXPECT_GE(stats.blocks, 2 * 20 * 15);
  EXPECT_LE(stats.blocks, 2 * 22 * 17);
}

TEST(TsdfVolumeTest, DepthNoiseWeightFallsWithTheSquareOfTheNoise) {
  // sigma(d) = 1.2 mm + 1.9 mm (d - 0.4)^2: 1 at 0.4 m; sigma(1.4 m) = 3.1 mm.
  EXPECT_FLOAT_EQ(internal::DepthNoiseWeight(0.4f, 0.0012f, 0.0019f), 1.0f);
  EXPECT_NEAR(internal::DepthNoiseWeight(1.4f, 0.0012f, 0.0019f), std::pow(1.2 / 3.1, 2), 1e-6);
  EXPECT_LT(internal::DepthNoiseWeight(4.0f, 0.0012f, 0.0019f), 0.0025f);
}

// A near view and a far view of the same plane that disagree by 3 cm: with the noise
// weights the near one wins, with unit weights they are averaged.
TEST(TsdfVolumeTest, NoiseWeightingLetsTheNearViewWin) {
  for (const bool weighting : {true, false}) {
    TsdfOptions options;
    options.max_depth_m = 4.5;
    options.depth_noise_weighting = weighting;
    std::unique_ptr<TsdfVolume> volume = MakeVolume(options);
    ASSERT_TRUE(volume->Integrate(FrontoParallelPlane(1.01), nullptr, SmallCamera(), Rigid3d::Identity()).ok());
    const Rigid3d three_metres_back(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, -3));
    ASSERT_TRUE(volume->Integrate(FrontoParallelPlane(4.04), nullptr, SmallCamera(), three_metres_back).ok());
    // Voxel (0, 0, 100), centre z = 1.005 m: tsdf 0.125 from the near view, 0.875 from the far.
    const float near_weight = weighting ? internal::DepthNoiseWeight(1.01f, 0.0012f, 0.0019f) : 1.0f;
    const float far_weight = weighting ? internal::DepthNoiseWeight(4.04f, 0.0012f, 0.0019f) : 1.0f;
    const TsdfVoxel v = VoxelOrDie(*volume, {0, 0, 100});
    EXPECT_FLOAT_EQ(v.weight, near_weight + far_weight) << weighting;
    EXPECT_NEAR(v.tsdf, (0.125 * near_weight + 0.875 * far_weight) / (near_weight + far_weight), 1e-4) << weighting;
    if (weighting) {
      EXPECT_LT(v.tsdf, 0.14);  // the far view moved the surface by under 1 mm
    }
  }
}

TEST(TsdfVolumeTest, WeightIsCappedAtMaxWeight) {
  TsdfOptions options;
  options.max_weight = 3;
  options.depth_noise_weighting = false;  // weight 1 per frame
  std::unique_ptr<TsdfVolume> volume = MakeVolume(options);
  const features::DepthImage depth = FrontoParallelPlane(1.01);
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(volume->Integrate(depth, nullptr, SmallCamera(), Rigid3d::Identity()).ok());
  EXPECT_EQ(VoxelOrDie(*volume, {0, 0, 100}).weight, 3.0f);
}

TEST(TsdfVolumeTest, ColourIsTheWeightedMean) {
  std::unique_ptr<TsdfVolume> volume = MakeVolume();
  const features::DepthImage depth = FrontoParallelPlane(1.01);
  const RgbImage first = testing::UniformRgb(SmallCamera(), 100, 50, 200);
  const RgbImage second = testing::UniformRgb(SmallCamera(), 200, 150, 0);
  ASSERT_TRUE(volume->Integrate(depth, &first, SmallCamera(), Rigid3d::Identity()).ok());
  EXPECT_EQ(VoxelOrDie(*volume, {3, -4, 100}).rgb, (std::array<uint8_t, 3>{100, 50, 200}));
  ASSERT_TRUE(volume->Integrate(depth, &second, SmallCamera(), Rigid3d::Identity()).ok());
  EXPECT_EQ(VoxelOrDie(*volume, {3, -4, 100}).rgb, (std::array<uint8_t, 3>{150, 100, 100}));
  absl::StatusOr<TriangleMesh> mesh = volume->ExtractMesh();
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  ASSERT_FALSE(mesh->faces.empty());
  ASSERT_EQ(mesh->vertex_colors.size(), mesh->vertices.size());
  EXPECT_EQ(mesh->vertex_colors[0], (Eigen::Matrix<uint8_t, 3, 1>(150, 100, 100)));
}

TEST(TsdfVolumeTest, MeshWithoutColourHasNoVertexColours) {
  std::unique_ptr<TsdfVolume> volume = MakeVolume();
  ASSERT_TRUE(volume->Integrate(FrontoParallelPlane(1.01), nullptr, SmallCamera(), Rigid3d::Identity()).ok());
  absl::StatusOr<TriangleMesh> mesh = volume->ExtractMesh();
  ASSERT_TRUE(mesh.ok());
  EXPECT_FALSE(mesh->faces.empty());
  EXPECT_TRUE(mesh->vertex_colors.empty());
  // The plane z = 1.01 m: every vertex on it.
  for (const Eigen::Vector3f& v : mesh->vertices) ASSERT_NEAR(v.z(), 1.01f, 1e-4f);
}

TEST(TsdfVolumeTest, SizesThatDoNotMatchTheCameraAreInvalidArgument) {
  std::unique_ptr<TsdfVolume> volume = MakeVolume();
  features::DepthImage depth = FrontoParallelPlane(1.0);
  const Camera wrong = Camera::Pinhole(80, 60, 50, 50, 39.5, 29.5);
  absl::Status status = volume->Integrate(depth, nullptr, wrong, Rigid3d::Identity());
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("depth image is 160x120"));
  const RgbImage small_rgb = testing::UniformRgb(wrong, 1, 2, 3);
  status = volume->Integrate(depth, &small_rgb, SmallCamera(), Rigid3d::Identity());
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("colour image is 80x60"));
  depth.depth_m.pop_back();
  EXPECT_EQ(volume->Integrate(depth, nullptr, SmallCamera(), Rigid3d::Identity()).code(),
            absl::StatusCode::kInvalidArgument);
  Camera no_focal = SmallCamera();
  no_focal.fx = 0;
  EXPECT_EQ(volume->Integrate(FrontoParallelPlane(1.0), nullptr, no_focal, Rigid3d::Identity()).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(volume->stats().integrated_frames, 0);
  EXPECT_EQ(volume->stats().blocks, 0);
}

TEST(TsdfVolumeTest, SwapOutAllNeedsASwapFolder) {
  std::unique_ptr<TsdfVolume> volume = MakeVolume();
  EXPECT_EQ(volume->SwapOutAll().code(), absl::StatusCode::kFailedPrecondition);
}

std::vector<TsdfVoxel> PlaneRegion(TsdfVolume& volume) {
  std::vector<TsdfVoxel> voxels;
  for (int k = 96; k < 112; ++k) {
    for (int j = -40; j < 40; ++j) {
      for (int i = -40; i < 40; ++i) voxels.push_back(VoxelOrDie(volume, {i, j, k}));
    }
  }
  return voxels;
}

TEST(TsdfVolumeTest, SwappedOutBlocksReadBackBitwiseIdentical) {
  a3d::testing::TempDir dir;
  TsdfOptions options;
  options.swap_dir = dir / "swap";
  std::unique_ptr<TsdfVolume> volume = MakeVolume(options);
  const RgbImage rgb = testing::UniformRgb(SmallCamera(), 7, 77, 177);
  // Two poses so that the values are not all alike.
  ASSERT_TRUE(volume->Integrate(FrontoParallelPlane(1.01), &rgb, SmallCamera(), Rigid3d::Identity()).ok());
  const Rigid3d turned(Eigen::Quaterniond(Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitY())), Eigen::Vector3d(0.03, 0, 0));
  ASSERT_TRUE(volume->Integrate(FrontoParallelPlane(1.0), &rgb, SmallCamera(), turned).ok());
  const std::vector<TsdfVoxel> before = PlaneRegion(*volume);
  const TsdfStats resident = volume->stats();

  ASSERT_TRUE(volume->SwapOutAll().ok());
  TsdfStats stats = volume->stats();
  EXPECT_EQ(stats.resident_blocks, 0);
  EXPECT_EQ(stats.resident_bytes, 0);
  EXPECT_EQ(stats.swapped_out_blocks, resident.blocks);
  EXPECT_EQ(stats.blocks_written, resident.blocks);
  EXPECT_EQ(static_cast<int64_t>(std::distance(std::filesystem::directory_iterator(options.swap_dir),
                                               std::filesystem::directory_iterator())),
            resident.blocks);

  const std::vector<TsdfVoxel> after = PlaneRegion(*volume);
  ASSERT_EQ(after.size(), before.size());
  for (size_t i = 0; i < before.size(); ++i) ASSERT_TRUE(testing::SameBits(before[i], after[i])) << i;
  stats = volume->stats();
  EXPECT_GT(stats.blocks_read, 0);
  EXPECT_EQ(stats.resident_blocks, stats.blocks_read);
  // Read back unchanged: swapping out again writes nothing.
  ASSERT_TRUE(volume->SwapOutAll().ok());
  EXPECT_EQ(volume->stats().blocks_written, resident.blocks);
  // The swap files go with the volume.
  volume.reset();
  EXPECT_TRUE(std::filesystem::is_empty(options.swap_dir));
}

// A camera sweeping along the wall z = 2 m, one metre from it, right and back.
std::vector<Rigid3d> WallSweep() {
  std::vector<Rigid3d> poses;
  for (int i = 0; i <= 20; ++i) {
    const double x = -1.5 + 0.3 * (i <= 10 ? i : 20 - i);
    poses.push_back(testing::LookAt({x, 0.1, 1.0}, {x + 0.2, 0, 2.0}));
  }
  return poses;
}

std::unique_ptr<TsdfVolume> IntegrateWall(const TsdfOptions& options) {
  std::unique_ptr<TsdfVolume> volume = MakeVolume(options);
  for (const Rigid3d& pose : WallSweep()) {
    const features::DepthImage depth = RenderPlane(SmallCamera(), pose, Eigen::Vector3d::UnitZ(), 2.0);
    const absl::Status status = volume->Integrate(depth, nullptr, SmallCamera(), pose);
    EXPECT_TRUE(status.ok()) << status;
    // After each frame the budget holds unless the frame alone needs more.
    const TsdfStats stats = volume->stats();
    if (options.memory_budget_bytes > 0) {
      EXPECT_LE(stats.resident_bytes, std::max<int64_t>(options.memory_budget_bytes, stats.peak_frame_blocks * 6144));
    }
  }
  return volume;
}

TEST(TsdfVolumeTest, MemoryBudgetSwapsButGivesTheSameMesh) {
  const std::unique_ptr<TsdfVolume> reference = IntegrateWall({});
  const TsdfStats reference_stats = reference->stats();
  EXPECT_EQ(reference_stats.blocks_written, 0);

  a3d::testing::TempDir dir;
  TsdfOptions options;
  options.swap_dir = dir / "swap";
  options.memory_budget_bytes = reference_stats.resident_bytes / 2;
  const std::unique_ptr<TsdfVolume> budgeted = IntegrateWall(options);
  const TsdfStats stats = budgeted->stats();
  EXPECT_EQ(stats.blocks, reference_stats.blocks);
  EXPECT_GT(stats.blocks_written, 0);
  EXPECT_GT(stats.blocks_read, 0);  // the sweep comes back over swapped-out blocks
  EXPECT_GT(stats.swapped_out_blocks, 0);
  // Bound: the blocks of the frame being integrated always stay resident, everything older
  // is evicted before the frame's blocks come in, so resident bytes never exceed
  // max(budget, one frame's blocks) <= budget + one frame's blocks. Here one frame's blocks
  // fit the budget, so the budget itself holds.
  const int64_t block_bytes = 512 * sizeof(TsdfVoxel);
  const int64_t frame_bytes = stats.peak_frame_blocks * block_bytes;
  EXPECT_LT(frame_bytes, options.memory_budget_bytes);
  EXPECT_LE(stats.peak_resident_bytes, std::max(options.memory_budget_bytes, frame_bytes));
  EXPECT_LE(stats.peak_resident_bytes, options.memory_budget_bytes + frame_bytes);
  EXPECT_LE(stats.peak_resident_bytes, options.memory_budget_bytes);
  std::cout << "budget " << options.memory_budget_bytes << " B (unlimited volume: " << reference_stats.resident_bytes
            << " B), peak resident " << stats.peak_resident_bytes << " B, largest frame " << frame_bytes << " B, written "
            << stats.blocks_written << ", read " << stats.blocks_read << "\n";

  absl::StatusOr<TriangleMesh> expected = reference->ExtractMesh();
  absl::StatusOr<TriangleMesh> mesh = budgeted->ExtractMesh();
  ASSERT_TRUE(expected.ok() && mesh.ok()) << mesh.status();
  ASSERT_GT(expected->faces.size(), 1000u);
  ASSERT_EQ(mesh->vertices.size(), expected->vertices.size());
  ASSERT_EQ(mesh->faces.size(), expected->faces.size());
  for (size_t i = 0; i < mesh->vertices.size(); ++i) ASSERT_EQ(mesh->vertices[i], expected->vertices[i]) << i;
  for (size_t i = 0; i < mesh->faces.size(); ++i) ASSERT_EQ(mesh->faces[i], expected->faces[i]) << i;
  // Extraction reads swapped-out blocks without making them resident.
  EXPECT_EQ(budgeted->stats().resident_blocks, stats.resident_blocks);
}

TEST(TsdfVolumeTest, ResultsDoNotDependOnTheThreadCount) {
  std::vector<TriangleMesh> meshes;
  for (int threads : {1, 2, 3}) {
    TsdfOptions options;
    options.threads = threads;
    std::unique_ptr<TsdfVolume> volume = IntegrateWall(options);
    absl::StatusOr<TriangleMesh> mesh = volume->ExtractMesh();
    ASSERT_TRUE(mesh.ok());
    meshes.push_back(*std::move(mesh));
  }
  for (size_t m = 1; m < meshes.size(); ++m) {
    ASSERT_EQ(meshes[m].vertices, meshes[0].vertices);
    ASSERT_EQ(meshes[m].faces, meshes[0].faces);
  }
}

void Overwrite(const std::filesystem::path& path, const std::string& content) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << content;
}

TEST(TsdfVolumeTest, DamagedSwapFileIsDataLossNamingIt) {
  a3d::testing::TempDir dir;
  TsdfOptions options;
  options.swap_dir = dir / "swap";
  std::unique_ptr<TsdfVolume> volume = MakeVolume(options);
  ASSERT_TRUE(volume->Integrate(FrontoParallelPlane(1.01), nullptr, SmallCamera(), Rigid3d::Identity()).ok());
  ASSERT_TRUE(volume->SwapOutAll().ok());
  // Block (0, 0, 12) holds the voxel (0, 0, 100).
  const std::filesystem::path file = options.swap_dir / "block_0_0_12.a3dtsdf";
  const absl::StatusOr<std::string> original = ReadFileToString(file);
  ASSERT_TRUE(original.ok()) << original.status();

  Overwrite(file, original->substr(0, original->size() - 5));  // truncated
  absl::Status status = volume->ExtractMesh().status();
  EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(status.message(), HasSubstr(file.string()));
  EXPECT_THAT(status.message(), HasSubstr("bytes"));

  std::string bad_magic = *original;
  bad_magic[0] = 'X';
  Overwrite(file, bad_magic);
  status = volume->VoxelAt({0, 0, 100}).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(status.message(), HasSubstr(file.string()));
  EXPECT_THAT(status.message(), HasSubstr("magic"));

  std::string flipped = *original;
  flipped[flipped.size() / 2] ^= 0x10;
  Overwrite(file, flipped);
  status = volume->VoxelAt({0, 0, 100}).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(status.message(), HasSubstr("checksum"));

  Overwrite(file, *original);
  EXPECT_TRUE(volume->VoxelAt({0, 0, 100}).ok());
  EXPECT_TRUE(volume->ExtractMesh().ok());
}

TEST(ReadRgbImageTest, ReadsRgbOrderAndNamesBadFiles) {
  a3d::testing::TempDir dir;
  const std::filesystem::path ppm = dir / "two.ppm";
  Overwrite(ppm, std::string("P6\n2 1\n255\n") + std::string("\x0a\x14\x1e\x28\x32\x3c", 6));
  absl::StatusOr<RgbImage> image = ReadRgbImage(ppm);
  ASSERT_TRUE(image.ok()) << image.status();
  EXPECT_EQ(image->width, 2);
  EXPECT_EQ(image->height, 1);
  EXPECT_EQ(image->rgb, (std::vector<uint8_t>{10, 20, 30, 40, 50, 60}));

  const absl::Status missing = ReadRgbImage(dir / "missing.png").status();
  EXPECT_EQ(missing.code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(missing.message(), HasSubstr("missing.png"));
  const std::filesystem::path garbage = dir / "garbage.png";
  Overwrite(garbage, "not an image");
  const absl::Status corrupt = ReadRgbImage(garbage).status();
  EXPECT_EQ(corrupt.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(corrupt.message(), HasSubstr("garbage.png"));
}

}  // namespace
}  // namespace a3d::fusion

#include "core/fusion/free_space.h"

#include <fstream>
#include <string>

#include "core/fusion/fusion_testing.h"
#include "core/util/file_io.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d::fusion {
namespace {

using ::testing::HasSubstr;
using testing::LookAt;
using testing::RenderPlane;
using testing::SmallCamera;

// A wall at z = 2 seen from the origin: the space in front of it is carved up to about
// 2 - margin, nothing at or behind the wall.
FreeSpaceGrid GridBeforeAWall(double wall_z_m = 2.0) {
  FreeSpaceOptions options;
  options.pixel_stride = 1;
  FreeSpaceGrid grid(options);
  const Camera camera = SmallCamera();
  EXPECT_TRUE(grid.Carve(RenderPlane(camera, Rigid3d::Identity(), Eigen::Vector3d::UnitZ(), wall_z_m), camera,
                         Rigid3d::Identity())
                  .ok());
  return grid;
}

TEST(FreeSpaceGrid, CarvesFromTheCameraToShortOfTheMeasuredSurface) {
  const FreeSpaceGrid grid = GridBeforeAWall();
  EXPECT_GT(grid.free_cells(), 0);
  EXPECT_TRUE(grid.IsFreeAt({0.01, 0.01, 0.05}));
  EXPECT_TRUE(grid.IsFreeAt({0.3, -0.2, 1.0}));
  EXPECT_TRUE(grid.IsFreeAt({0.01, 0.01, 1.93}));
  EXPECT_FALSE(grid.IsFreeAt({0.01, 0.01, 1.99}));  // within the 4 cm margin
  EXPECT_FALSE(grid.IsFreeAt({0.01, 0.01, 2.01}));  // the wall
  EXPECT_FALSE(grid.IsFreeAt({0.01, 0.01, 2.5}));   // behind it
  EXPECT_FALSE(grid.IsFreeAt({0.01, 0.01, -0.5}));  // behind the camera
  EXPECT_FALSE(grid.IsFreeAt({1.9, 0.01, 1.0}));    // outside the field of view (half-width 0.8 m at 1 m)
}

TEST(FreeSpaceGrid, DepthOutsideTheRangeOrOfAnotherSizeCarvesNothing) {
  FreeSpaceOptions options;
  options.max_depth_m = 1.5;
  FreeSpaceGrid grid(options);
  const Camera camera = SmallCamera();
  ASSERT_TRUE(grid.Carve(RenderPlane(camera, Rigid3d::Identity(), Eigen::Vector3d::UnitZ(), 2.0), camera,
                         Rigid3d::Identity())
                  .ok());
  EXPECT_EQ(grid.free_cells(), 0);
  const absl::Status status =
      grid.Carve(RenderPlane(SmallCamera(), Rigid3d::Identity(), Eigen::Vector3d::UnitZ(), 1.0),
                 Camera::Pinhole(320, 240, 200, 200, 159.5, 119.5), Rigid3d::Identity());
  EXPECT_THAT(status.message(), HasSubstr("depth image is 160x120, the camera 320x240"));
}

TEST(FreeSpaceGrid, ARayThatMeetsTheSurfaceItSawIsAccepted) {
  const FreeSpaceGrid grid = GridBeforeAWall();
  const UnobservedCheckOptions check;
  // Straight at the wall: 4-6 cm of unobserved skin.
  EXPECT_FALSE(grid.ThroughUnobserved({0.05, 0.02, 0.5}, Eigen::Vector3d::UnitZ(), 1.5, {0, 0, 1}, check));
  // Grazing it at 3 degrees: 0.8 m of skin along the ray, 4 cm deep along the normal.
  const Eigen::Vector3d grazing = Eigen::Vector3d(1, 0, 0.05).normalized();
  const double to_wall_m = 0.1 / grazing.z();
  EXPECT_FALSE(grid.ThroughUnobserved({-1.2, 0.02, 1.9}, grazing, to_wall_m, {0, 0, -3}, check));
  // From unobserved space behind the camera into the free space and on to the wall.
  EXPECT_FALSE(grid.ThroughUnobserved({0.05, 0.02, -1.0}, Eigen::Vector3d::UnitZ(), 3.0, {0, 0, 1}, check));
  // A hit that is reached before the ray ever was in free space.
  EXPECT_FALSE(grid.ThroughUnobserved({0.05, 0.02, -1.0}, Eigen::Vector3d::UnitZ(), 0.5, {0, 0, 1}, check));
}

TEST(FreeSpaceGrid, ARayThroughAHoleInTheMeshStopsWhereTheScanStoppedSeeing) {
  // The mesh lacks the wall at z = 2 (say it was not fused), so the ray's hit is a surface
  // at z = 3 that the scan never saw in front of: the surface is placed at the wall.
  const FreeSpaceGrid grid = GridBeforeAWall();
  const UnobservedCheckOptions check;
  const std::optional<double> surface_m =
      grid.ThroughUnobserved({0.05, 0.02, 0.5}, Eigen::Vector3d::UnitZ(), 2.5, {0, 0, 1}, check);
  ASSERT_TRUE(surface_m.has_value());
  EXPECT_NEAR(0.5 + *surface_m, 1.96, 0.025);  // 2 m less the margin, within a cell
}

TEST(FreeSpaceGrid, AHoleIsFoundAlsoWhenTheRayComesOutIntoSeenSpaceBehindIt) {
  // A second camera looks back from z = 4 at the other side of a 0.5 m thick slab
  // (z = 2 .. 2.5): free on both sides, unobserved inside. The mesh lacks the slab, so the
  // ray hits the far wall at z = 5.
  FreeSpaceGrid grid = GridBeforeAWall(2.0);
  const Camera camera = SmallCamera();
  const Rigid3d looking_back = LookAt({0, 0, 4}, {0, 0, 0});
  ASSERT_TRUE(grid.Carve(RenderPlane(camera, looking_back, Eigen::Vector3d::UnitZ(), 2.5), camera, looking_back).ok());
  EXPECT_TRUE(grid.IsFreeAt({0.01, 0.01, 3.0}));
  EXPECT_FALSE(grid.IsFreeAt({0.01, 0.01, 2.25}));
  const UnobservedCheckOptions check;
  const std::optional<double> surface_m =
      grid.ThroughUnobserved({0.05, 0.02, 0.5}, Eigen::Vector3d::UnitZ(), 4.5, {0, 0, 1}, check);
  ASSERT_TRUE(surface_m.has_value());
  EXPECT_NEAR(0.5 + *surface_m, 1.96, 0.025);
}

TEST(FreeSpaceGrid, AGapShorterThanAHoleIsCoverageNotAHole) {
  // Both cameras see the same thin sheet at z = 2: unobserved from about 1.96 to 2.04
  // (4-8 cm after the cells' quantization), under the 10 cm a hole needs. (The mesh lacking the sheet is what this stands for: the
  // run is too short to tell.)
  FreeSpaceGrid grid = GridBeforeAWall(2.0);
  const Camera camera = SmallCamera();
  const Rigid3d looking_back = LookAt({0, 0, 4}, {0, 0, 0});
  ASSERT_TRUE(grid.Carve(RenderPlane(camera, looking_back, Eigen::Vector3d::UnitZ(), 2.0), camera, looking_back).ok());
  UnobservedCheckOptions check;
  EXPECT_FALSE(grid.ThroughUnobserved({0.05, 0.02, 0.5}, Eigen::Vector3d::UnitZ(), 3.0, {0, 0, 1}, check));
  check.min_hole_m = 0.03;
  EXPECT_TRUE(grid.ThroughUnobserved({0.05, 0.02, 0.5}, Eigen::Vector3d::UnitZ(), 3.0, {0, 0, 1}, check));
}

TEST(FreeSpaceGrid, NegativeCoordinatesHaveTheirOwnCells) {
  FreeSpaceOptions options;
  options.pixel_stride = 1;
  FreeSpaceGrid grid(options);
  const Camera camera = SmallCamera();
  const Rigid3d pose = LookAt({-3, -3, -3}, {-3, -3, -6});
  ASSERT_TRUE(grid.Carve(RenderPlane(camera, pose, Eigen::Vector3d::UnitZ(), -5.0), camera, pose).ok());
  EXPECT_TRUE(grid.IsFreeAt({-3.01, -3.01, -4.0}));
  EXPECT_FALSE(grid.IsFreeAt({3.01, 3.01, 4.0}));
  EXPECT_FALSE(grid.IsFreeAt({-3.01, -3.01, -5.5}));
}

TEST(FreeSpaceGrid, WritesAndReadsBackTheSameCells) {
  const FreeSpaceGrid grid = GridBeforeAWall();
  const ::a3d::testing::TempDir dir;
  ASSERT_TRUE(grid.Write(dir / "free_space.bin").ok());
  absl::StatusOr<FreeSpaceGrid> read = FreeSpaceGrid::Read(dir / "free_space.bin");
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->free_cells(), grid.free_cells());
  EXPECT_EQ(read->blocks(), grid.blocks());
  EXPECT_DOUBLE_EQ(read->cell_size_m(), grid.cell_size_m());
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0.01, 0.01, 1.0), Eigen::Vector3d(0.01, 0.01, 2.5)}) {
    EXPECT_EQ(read->IsFreeAt(p), grid.IsFreeAt(p)) << p.transpose();
  }
}

TEST(FreeSpaceGrid, ReadNamesTheFileAndWhatIsWrongWithIt) {
  const FreeSpaceGrid grid = GridBeforeAWall();
  const ::a3d::testing::TempDir dir;
  ASSERT_TRUE(grid.Write(dir / "good.bin").ok());
  const std::string bytes = ::a3d::testing::ReadTextFile(dir / "good.bin");
  ::a3d::testing::WriteTextFile(dir / "cut.bin", bytes.substr(0, bytes.size() - 10));
  ::a3d::testing::WriteTextFile(dir / "other.bin", "ply\nformat ascii 1.0\n");
  EXPECT_THAT(FreeSpaceGrid::Read(dir / "cut.bin").status().message(),
              ::testing::AllOf(HasSubstr("cut.bin"), HasSubstr("blocks announced")));
  EXPECT_THAT(FreeSpaceGrid::Read(dir / "other.bin").status().message(),
              ::testing::AllOf(HasSubstr("other.bin"), HasSubstr("wrong magic")));
  EXPECT_FALSE(FreeSpaceGrid::Read(dir / "missing.bin").ok());
}

}  // namespace
}  // namespace a3d::fusion

#include "core/mesh/gltf_io.h"

#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/support/test_support.h"

namespace a3d {
namespace {

TriangleMesh ColouredTetrahedron() {
  TriangleMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1.5f}};
  mesh.faces = {{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {0, 3, 2}};
  mesh.vertex_colors = {{255, 0, 0}, {0, 255, 0}, {0, 0, 255}, {10, 20, 30}};
  return mesh;
}

TEST(Glb, RoundTripKeepsPositionsColoursAndFaces) {
  testing::TempDir temp;
  const TriangleMesh mesh = ColouredTetrahedron();
  const std::filesystem::path path = temp.path() / "mesh.glb";
  ASSERT_TRUE(WriteGlb(mesh, path).ok());
  std::ifstream file(path, std::ios::binary);
  char magic[4] = {};
  file.read(magic, 4);
  EXPECT_EQ(std::string(magic, 4), "glTF");
  const absl::StatusOr<TriangleMesh> read = ReadGlb(path);
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->vertices, mesh.vertices);
  EXPECT_EQ(read->faces, mesh.faces);
  EXPECT_EQ(read->vertex_colors, mesh.vertex_colors);
}

TEST(Glb, WithoutColoursHasNoColourAttribute) {
  testing::TempDir temp;
  TriangleMesh mesh = ColouredTetrahedron();
  mesh.vertex_colors.clear();
  ASSERT_TRUE(WriteGlb(mesh, temp.path() / "plain.glb").ok());
  const absl::StatusOr<TriangleMesh> read = ReadGlb(temp.path() / "plain.glb");
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_TRUE(read->vertex_colors.empty());
  EXPECT_EQ(read->faces.size(), 4u);
}

TEST(Glb, EmptyOrInvalidMeshesAreRefused) {
  testing::TempDir temp;
  EXPECT_EQ(WriteGlb(TriangleMesh{}, temp.path() / "empty.glb").code(), absl::StatusCode::kInvalidArgument);
  TriangleMesh bad = ColouredTetrahedron();
  bad.faces.push_back({0, 1, 9});
  EXPECT_EQ(WriteGlb(bad, temp.path() / "bad.glb").code(), absl::StatusCode::kInvalidArgument);
  EXPECT_FALSE(std::filesystem::exists(temp.path() / "bad.glb"));
  std::ofstream(temp.path() / "junk.glb") << "not a glb";
  const absl::StatusOr<TriangleMesh> junk = ReadGlb(temp.path() / "junk.glb");
  ASSERT_EQ(junk.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(junk.status().message()), ::testing::HasSubstr("junk.glb"));
}

}  // namespace
}  // namespace a3d

#include "core/mesh/ply_io.h"

#include <cstring>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;
using testing::TempDir;

// A unit cube (12 faces) with every optional attribute set.
TriangleMesh LabelledCube() {
  TriangleMesh mesh;
  for (int i = 0; i < 8; ++i) {
    mesh.vertices.emplace_back(i & 1, (i >> 1) & 1, (i >> 2) & 1);
    mesh.vertex_colors.emplace_back(30 * i, 255 - 30 * i, 7);
  }
  mesh.vertices[5].x() = 1.0f / 3.0f;  // not exactly representable in decimal
  mesh.faces = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (int f = 0; f < 12; ++f) {
    mesh.face_roi.push_back(f < 4 ? -1 : f);
    mesh.face_visible.push_back(f % 3 != 0);
  }
  return mesh;
}

void ExpectSameMesh(const TriangleMesh& a, const TriangleMesh& b) {
  EXPECT_EQ(a.vertices, b.vertices);
  EXPECT_EQ(a.faces, b.faces);
  EXPECT_EQ(a.vertex_colors, b.vertex_colors);
  EXPECT_EQ(a.face_roi, b.face_roi);
  EXPECT_EQ(a.face_visible, b.face_visible);
}

std::string ErrorOf(std::string_view content) {
  const absl::StatusOr<TriangleMesh> mesh = ParsePly(content, "mesh.ply");
  return mesh.ok() ? "OK" : std::string(mesh.status().message());
}

template <typename T>
void AppendRaw(T value, std::string* out) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out->append(bytes, sizeof(T));
}

TEST(PlyIoTest, BinaryRoundTripIsExact) {
  TempDir dir;
  const TriangleMesh mesh = LabelledCube();
  ASSERT_TRUE(WritePly(mesh, dir / "cube.ply").ok());
  absl::StatusOr<TriangleMesh> read = ReadPly(dir / "cube.ply");
  ASSERT_TRUE(read.ok()) << read.status();
  ExpectSameMesh(*read, mesh);
  EXPECT_THAT(testing::ReadTextFile(dir / "cube.ply"),
              HasSubstr("format binary_little_endian 1.0\n"));
}

TEST(PlyIoTest, AsciiRoundTripIsExact) {
  TempDir dir;
  const TriangleMesh mesh = LabelledCube();
  ASSERT_TRUE(WritePly(mesh, dir / "cube.ply", {.binary = false}).ok());
  absl::StatusOr<TriangleMesh> read = ReadPly(dir / "cube.ply");
  ASSERT_TRUE(read.ok()) << read.status();
  ExpectSameMesh(*read, mesh);
}

TEST(PlyIoTest, RoundTripWithoutOptionalAttributes) {
  TempDir dir;
  TriangleMesh mesh = LabelledCube();
  mesh.vertex_colors.clear();
  mesh.face_roi.clear();
  mesh.face_visible.clear();
  ASSERT_TRUE(WritePly(mesh, dir / "plain.ply").ok());
  absl::StatusOr<TriangleMesh> read = ReadPly(dir / "plain.ply");
  ASSERT_TRUE(read.ok()) << read.status();
  ExpectSameMesh(*read, mesh);
}

TEST(PlyIoTest, WriteRejectsInvalidMesh) {
  TempDir dir;
  TriangleMesh mesh = LabelledCube();
  mesh.faces[3][1] = 8;
  const absl::Status status = WritePly(mesh, dir / "bad.ply");
  EXPECT_THAT(std::string(status.message()), AllOf(HasSubstr("bad.ply"), HasSubstr("face 3")));
  EXPECT_FALSE(std::filesystem::exists(dir / "bad.ply"));
}

// What Open3D writes: double coordinates, normals, uchar colours, uint indices.
TEST(PlyIoTest, ReadsOpen3dStyleBinary) {
  std::string content =
      "ply\nformat binary_little_endian 1.0\ncomment Created by Open3D\n"
      "element vertex 3\nproperty double x\nproperty double y\nproperty double z\n"
      "property double nx\nproperty double ny\nproperty double nz\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\n"
      "element face 1\nproperty list uchar uint vertex_indices\nend_header\n";
  for (int v = 0; v < 3; ++v) {
    for (double value : {v * 1.0, v * 2.0, 0.5, 0.0, 0.0, 1.0}) AppendRaw(value, &content);
    for (uint8_t channel : {uint8_t(10 * v), uint8_t(20), uint8_t(30)}) AppendRaw(channel, &content);
  }
  AppendRaw(uint8_t(3), &content);
  for (uint32_t index : {0u, 1u, 2u}) AppendRaw(index, &content);
  absl::StatusOr<TriangleMesh> mesh = ParsePly(content, "open3d.ply");
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  ASSERT_EQ(mesh->vertices.size(), 3u);
  EXPECT_EQ(mesh->vertices[2], Eigen::Vector3f(2, 4, 0.5));
  EXPECT_EQ(mesh->vertex_colors[1], (Eigen::Matrix<uint8_t, 3, 1>(10, 20, 30)));
  EXPECT_EQ(mesh->faces, std::vector<Eigen::Vector3i>{Eigen::Vector3i(0, 1, 2)});
  EXPECT_TRUE(mesh->face_roi.empty());
}

// MeshLab-style ASCII with CRLF lines, extra properties, an extra element and a quad.
TEST(PlyIoTest, ReadsMeshLabStyleAsciiWithQuadsAndExtras) {
  const std::string content =
      "ply\r\nformat ascii 1.0\r\ncomment VCGLIB generated\r\nobj_info x\r\n"
      "element vertex 4\r\nproperty float x\r\nproperty float y\r\nproperty float z\r\n"
      "property float quality\r\nproperty list uchar float texcoord\r\n"
      "element face 1\r\nproperty list uchar int vertex_indices\r\nproperty uchar alpha\r\n"
      "element edge 1\r\nproperty int vertex1\r\nproperty int vertex2\r\nend_header\r\n"
      "0 0 0 1.5 2 0 0\r\n1 0 0 1 0\r\n1 1 0 1 0\r\n0 1 +0 1 2 1 1\r\n"
      "4 0 1 2 3 255\r\n0 1\r\n";
  absl::StatusOr<TriangleMesh> mesh = ParsePly(content, "meshlab.ply");
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  EXPECT_EQ(mesh->vertices.size(), 4u);
  EXPECT_EQ(mesh->faces, (std::vector<Eigen::Vector3i>{{0, 1, 2}, {0, 2, 3}}));
  EXPECT_DOUBLE_EQ(SurfaceArea(*mesh), 1.0);
}

TEST(PlyIoTest, ReadsBigEndianAndFloatColours) {
  std::string content =
      "ply\nformat binary_big_endian 1.0\nelement vertex 1\nproperty float x\n"
      "property float y\nproperty float z\nproperty float red\nproperty float green\n"
      "property float blue\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n";
  for (float value : {1.5f, -2.0f, 3.0f, 1.0f, 0.5f, 0.0f}) {
    char bytes[4];
    std::memcpy(bytes, &value, 4);
    content.append({bytes[3], bytes[2], bytes[1], bytes[0]});
  }
  absl::StatusOr<TriangleMesh> mesh = ParsePly(content, "be.ply");
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  EXPECT_EQ(mesh->vertices[0], Eigen::Vector3f(1.5f, -2.0f, 3.0f));
  EXPECT_EQ(mesh->vertex_colors[0], (Eigen::Matrix<uint8_t, 3, 1>(255, 128, 0)));
}

TEST(PlyIoTest, TruncatedBinaryBodyNamesElement) {
  TempDir dir;
  ASSERT_TRUE(WritePly(LabelledCube(), dir / "cube.ply").ok());
  const std::string content = testing::ReadTextFile(dir / "cube.ply");
  EXPECT_THAT(ErrorOf(content.substr(0, content.size() - 20)),
              AllOf(HasSubstr("mesh.ply: truncated body: face 10 of 12")));
  // Every truncation point fails cleanly (no crash, no partial mesh).
  for (size_t size = 0; size < content.size(); ++size) {
    EXPECT_NE(ErrorOf(content.substr(0, size)), "OK") << size;
  }
}

TEST(PlyIoTest, BadHeadersAreNamed) {
  EXPECT_THAT(ErrorOf("solid stl\n"), HasSubstr("mesh.ply: not a PLY file"));
  EXPECT_THAT(ErrorOf("ply\nformat ascii 1.0\nelement vertex 1\n"),
              HasSubstr("no end_header line"));
  EXPECT_THAT(ErrorOf("ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\n"),
              HasSubstr("header line 4: unknown property type 'float128'"));
  EXPECT_THAT(ErrorOf("ply\nformat ascii 1.0\nelement vertex many\nend_header\n"),
              HasSubstr("header line 3: element count 'many' is not a count"));
  EXPECT_THAT(ErrorOf("ply\nformat binary_middle_endian 1.0\nend_header\n"),
              HasSubstr("unknown format"));
  EXPECT_THAT(ErrorOf("ply\nformat ascii 1.0\nelement face 0\nend_header\n"),
              HasSubstr("no 'vertex' element"));
  EXPECT_THAT(ErrorOf("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n"),
              HasSubstr("lacks scalar property x, y or z"));
}

TEST(PlyIoTest, BadBodyValuesAreNamed) {
  const std::string header =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  EXPECT_EQ(ErrorOf(header + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"), "OK");
  EXPECT_THAT(ErrorOf(header + "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n"),
              HasSubstr("mesh.ply: face 0 has vertex index 3 out of range (the file has 3 vertices)"));
  EXPECT_THAT(ErrorOf(header + "0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n"), HasSubstr("vertex index -1"));
  EXPECT_THAT(ErrorOf(header + "0 0 0\n1 abc 0\n0 1 0\n3 0 1 2\n"),
              HasSubstr("vertex 1, property 'y': 'abc' is not a number"));
  EXPECT_THAT(ErrorOf(header + "0 0 0\n1 0 0\n0 1 0\n2 0 1\n"),
              HasSubstr("face 0 has 2 vertex indices"));
  EXPECT_THAT(ErrorOf(header + "0 0 0\n1 0 0\n0 1 0\n3 0 1\n"),
              HasSubstr("truncated body: face 0 of 1"));
}

TEST(PlyIoTest, MissingFileIsNotFound) {
  TempDir dir;
  EXPECT_EQ(ReadPly(dir / "none.ply").status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace a3d

#include "core/mesh/gltf_io.h"

#include <cstring>
#include <sstream>

// tinygltf (Debian's libtinygltf, a compiled library): declarations only here.
#include <tiny_gltf.h>

#include "absl/strings/str_cat.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d {
namespace {

// Appends `bytes` to the buffer, padded to 4 bytes (glTF accessor alignment), and returns a
// buffer view over them.
int AppendView(tinygltf::Model* model, const void* bytes, size_t size, int target) {
  std::vector<unsigned char>& data = model->buffers[0].data;
  const size_t offset = data.size();
  data.resize(offset + size);
  std::memcpy(data.data() + offset, bytes, size);
  data.resize((data.size() + 3) / 4 * 4, 0);
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = offset;
  view.byteLength = size;
  view.target = target;
  model->bufferViews.push_back(view);
  return static_cast<int>(model->bufferViews.size()) - 1;
}

int AppendAccessor(tinygltf::Model* model, int view, int component_type, int type, size_t count, bool normalized) {
  tinygltf::Accessor accessor;
  accessor.bufferView = view;
  accessor.componentType = component_type;
  accessor.type = type;
  accessor.count = count;
  accessor.normalized = normalized;
  model->accessors.push_back(accessor);
  return static_cast<int>(model->accessors.size()) - 1;
}

tinygltf::Model ToGltf(const TriangleMesh& mesh) {
  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = "Attention3D";
  model.buffers.resize(1);
  tinygltf::Primitive primitive;
  primitive.mode = TINYGLTF_MODE_TRIANGLES;

  const int positions_view = AppendView(&model, mesh.vertices.data(), mesh.vertices.size() * sizeof(Eigen::Vector3f),
                                        TINYGLTF_TARGET_ARRAY_BUFFER);
  const int positions = AppendAccessor(&model, positions_view, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3,
                                       mesh.vertices.size(), false);
  Eigen::Vector3f low = mesh.vertices.front(), high = mesh.vertices.front();
  for (const Eigen::Vector3f& v : mesh.vertices) low = low.cwiseMin(v), high = high.cwiseMax(v);
  model.accessors[positions].minValues = {low.x(), low.y(), low.z()};
  model.accessors[positions].maxValues = {high.x(), high.y(), high.z()};
  primitive.attributes["POSITION"] = positions;

  if (!mesh.vertex_colors.empty()) {
    const int colors_view = AppendView(&model, mesh.vertex_colors.data(), mesh.vertex_colors.size() * 3,
                                       TINYGLTF_TARGET_ARRAY_BUFFER);
    model.bufferViews[colors_view].byteStride = 0;
    primitive.attributes["COLOR_0"] = AppendAccessor(&model, colors_view, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE,
                                                     TINYGLTF_TYPE_VEC3, mesh.vertex_colors.size(), true);
  }
  std::vector<uint32_t> indices;
  indices.reserve(mesh.faces.size() * 3);
  for (const Eigen::Vector3i& face : mesh.faces) {
    for (int k = 0; k < 3; ++k) indices.push_back(static_cast<uint32_t>(face[k]));
  }
  const int indices_view = AppendView(&model, indices.data(), indices.size() * sizeof(uint32_t),
                                      TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
  primitive.indices = AppendAccessor(&model, indices_view, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, TINYGLTF_TYPE_SCALAR,
                                     indices.size(), false);
  tinygltf::Mesh gltf_mesh;
  gltf_mesh.primitives.push_back(primitive);
  model.meshes.push_back(gltf_mesh);
  tinygltf::Node node;
  node.mesh = 0;
  model.nodes.push_back(node);
  tinygltf::Scene scene;
  scene.nodes = {0};
  model.scenes.push_back(scene);
  model.defaultScene = 0;
  return model;
}

// The accessor's elements as bytes, checked against the buffer's size.
absl::StatusOr<const unsigned char*> AccessorData(const tinygltf::Model& model, int index, size_t element_bytes,
                                                  const std::string& where) {
  if (index < 0 || index >= static_cast<int>(model.accessors.size())) {
    return absl::DataLossError(absl::StrCat(where, ": accessor ", index, " does not exist"));
  }
  const tinygltf::Accessor& accessor = model.accessors[index];
  if (accessor.bufferView < 0 || accessor.bufferView >= static_cast<int>(model.bufferViews.size())) {
    return absl::DataLossError(absl::StrCat(where, ": accessor ", index, " has no buffer view"));
  }
  const tinygltf::BufferView& view = model.bufferViews[accessor.bufferView];
  if (view.buffer < 0 || view.buffer >= static_cast<int>(model.buffers.size()) ||
      view.byteOffset + accessor.byteOffset + accessor.count * element_bytes > model.buffers[view.buffer].data.size()) {
    return absl::DataLossError(absl::StrCat(where, ": accessor ", index, " runs past its buffer"));
  }
  return model.buffers[view.buffer].data.data() + view.byteOffset + accessor.byteOffset;
}

}  // namespace

absl::Status WriteGlb(const TriangleMesh& mesh, const std::filesystem::path& path) {
  A3D_RETURN_IF_ERROR(ValidateMesh(mesh));
  if (mesh.vertices.empty() || mesh.faces.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(path.string(), ": cannot write an empty mesh as glTF"));
  }
  tinygltf::Model model = ToGltf(mesh);
  std::ostringstream stream;
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToStream(&model, stream, /*prettyPrint=*/false, /*writeBinary=*/true)) {
    return absl::InternalError(absl::StrCat(path.string(), ": tinygltf could not write the glTF binary"));
  }
  return WriteFileAtomically(path, stream.str());
}

absl::StatusOr<TriangleMesh> ReadGlb(const std::filesystem::path& path) {
  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  std::string error, warning;
  if (!loader.LoadBinaryFromFile(&model, &error, &warning, path.string())) {
    return absl::DataLossError(absl::StrCat(path.string(), ": not a readable glTF binary: ", error));
  }
  const std::string where = path.string();
  if (model.meshes.size() != 1 || model.meshes[0].primitives.size() != 1) {
    return absl::DataLossError(absl::StrCat(where, ": expected one mesh with one primitive"));
  }
  const tinygltf::Primitive& primitive = model.meshes[0].primitives[0];
  const auto position = primitive.attributes.find("POSITION");
  if (position == primitive.attributes.end()) return absl::DataLossError(absl::StrCat(where, ": no POSITION"));
  TriangleMesh mesh;
  const size_t vertices = model.accessors.at(position->second).count;
  A3D_ASSIGN_OR_RETURN(const unsigned char* positions, AccessorData(model, position->second, 12, where));
  mesh.vertices.resize(vertices);
  std::memcpy(mesh.vertices.data(), positions, vertices * 12);
  if (const auto color = primitive.attributes.find("COLOR_0"); color != primitive.attributes.end()) {
    A3D_ASSIGN_OR_RETURN(const unsigned char* colors, AccessorData(model, color->second, 3, where));
    mesh.vertex_colors.resize(vertices);
    std::memcpy(mesh.vertex_colors.data(), colors, vertices * 3);
  }
  const size_t index_count = primitive.indices >= 0 ? model.accessors.at(primitive.indices).count : 0;
  A3D_ASSIGN_OR_RETURN(const unsigned char* index_bytes, AccessorData(model, primitive.indices, 4, where));
  std::vector<uint32_t> indices(index_count);
  std::memcpy(indices.data(), index_bytes, index_count * 4);
  for (size_t i = 0; i + 2 < indices.size(); i += 3) {
    mesh.faces.emplace_back(static_cast<int>(indices[i]), static_cast<int>(indices[i + 1]), static_cast<int>(indices[i + 2]));
  }
  A3D_RETURN_IF_ERROR(ValidateMesh(mesh));
  return mesh;
}

}  // namespace a3d

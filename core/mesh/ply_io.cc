#include "core/mesh/ply_io.h"

#include <algorithm>
#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>

#include "absl/strings/str_cat.h"
#include "core/mesh/ply_format.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d {
namespace {

// ------------------------------------------------------------------ reading

// What a property of the vertex or face element means to the mesh.
enum Role { kSkip, kX, kY, kZ, kRed, kGreen, kBlue, kIndices, kRoi, kVisible, kNumRoles };

struct ElementRoles {
  std::vector<Role> roles;  // one per property
  std::array<bool, kNumRoles> present = {};
  bool colour_is_float = false;
};

ElementRoles AssignRoles(const ply::Element& element) {
  struct Named {
    const char* name;
    Role role;
    bool is_list;
  };
  static constexpr Named kNamed[] = {
      {"x", kX, false},           {"y", kY, false},         {"z", kZ, false},
      {"red", kRed, false},       {"green", kGreen, false}, {"blue", kBlue, false},
      {"vertex_indices", kIndices, true}, {"vertex_index", kIndices, true},
      {"roi_id", kRoi, false},    {"visible", kVisible, false},
  };
  ElementRoles out;
  for (const ply::Property& property : element.properties) {
    Role role = kSkip;
    for (const Named& named : kNamed) {
      if (property.name == named.name && property.is_list == named.is_list &&
          !out.present[named.role]) {
        role = named.role;
      }
    }
    out.roles.push_back(role);
    out.present[role] = true;
    if (role == kRed) out.colour_is_float = ply::IsFloatingPoint(property.type);
  }
  return out;
}

// One element instance: the scalar of each role and the index list.
struct Instance {
  std::array<double, kNumRoles> scalar = {};
  std::vector<int64_t> indices;
};

uint8_t ToColourChannel(double value, bool is_float) {
  const double scaled = is_float ? value * 255.0 : value;
  if (!(scaled > 0)) return 0;
  return static_cast<uint8_t>(std::lround(std::min(scaled, 255.0)));
}

class MeshParser {
 public:
  MeshParser(const ply::Header& header, std::string_view body, std::string_view file_name)
      : header_(header), reader_(body, header.format), file_name_(file_name) {}

  absl::StatusOr<TriangleMesh> Parse();

 private:
  absl::Status Error(std::string_view what) const {
    return absl::InvalidArgumentError(absl::StrCat(ToAbsl(file_name_), ": ", ToAbsl(what)));
  }
  absl::Status ReadValue(const ply::Element& element, int64_t index,
                         const ply::Property& property, ply::ScalarType type, double* value);
  absl::Status ReadInstance(const ply::Element& element, const ElementRoles& roles,
                            int64_t index, Instance* instance);
  void AddVertex(const ElementRoles& roles, const Instance& instance);
  absl::Status AddFace(const ElementRoles& roles, const Instance& instance, int64_t index);
  absl::Status CheckRequired(int vertex_element, int face_element) const;

  const ply::Header& header_;
  ply::BodyReader reader_;
  std::string_view file_name_;
  int64_t num_vertices_ = 0;
  TriangleMesh mesh_;
};

absl::Status MeshParser::ReadValue(const ply::Element& element, int64_t index,
                                   const ply::Property& property, ply::ScalarType type,
                                   double* value) {
  switch (reader_.Read(type, value)) {
    case ply::BodyReader::Result::kOk:
      return absl::OkStatus();
    case ply::BodyReader::Result::kEnd:
      return Error(absl::StrCat("truncated body: ", element.name, " ", index, " of ",
                                element.count, " ends before property '", property.name, "'"));
    case ply::BodyReader::Result::kMalformed:
      break;
  }
  return Error(absl::StrCat(element.name, " ", index, ", property '", property.name, "': '",
                            ToAbsl(reader_.bad_token()), "' is not a number"));
}

absl::Status MeshParser::ReadInstance(const ply::Element& element, const ElementRoles& roles,
                                      int64_t index, Instance* instance) {
  instance->indices.clear();
  for (size_t p = 0; p < element.properties.size(); ++p) {
    const ply::Property& property = element.properties[p];
    double value = 0;
    if (!property.is_list) {
      A3D_RETURN_IF_ERROR(ReadValue(element, index, property, property.type, &value));
      instance->scalar[roles.roles[p]] = value;
      continue;
    }
    A3D_RETURN_IF_ERROR(ReadValue(element, index, property, property.count_type, &value));
    if (!(value >= 0 && value == std::floor(value) && value < (1 << 20))) {
      return Error(absl::StrCat(element.name, " ", index, ", property '", property.name,
                                "': bad list length ", value));
    }
    const int length = static_cast<int>(value);
    for (int k = 0; k < length; ++k) {
      A3D_RETURN_IF_ERROR(ReadValue(element, index, property, property.type, &value));
      if (roles.roles[p] == kIndices) instance->indices.push_back(std::llround(value));
    }
  }
  return absl::OkStatus();
}

void MeshParser::AddVertex(const ElementRoles& roles, const Instance& instance) {
  mesh_.vertices.emplace_back(instance.scalar[kX], instance.scalar[kY], instance.scalar[kZ]);
  if (roles.present[kRed] && roles.present[kGreen] && roles.present[kBlue]) {
    mesh_.vertex_colors.emplace_back(ToColourChannel(instance.scalar[kRed], roles.colour_is_float),
                                     ToColourChannel(instance.scalar[kGreen], roles.colour_is_float),
                                     ToColourChannel(instance.scalar[kBlue], roles.colour_is_float));
  }
}

absl::Status MeshParser::AddFace(const ElementRoles& roles, const Instance& instance,
                                 int64_t index) {
  const std::vector<int64_t>& corners = instance.indices;
  if (corners.size() < 3) {
    return Error(absl::StrCat("face ", index, " has ", corners.size(),
                              " vertex indices (a face needs at least 3)"));
  }
  for (int64_t corner : corners) {
    if (corner < 0 || corner >= num_vertices_) {
      return Error(absl::StrCat("face ", index, " has vertex index ", corner,
                                " out of range (the file has ", num_vertices_, " vertices)"));
    }
  }
  for (size_t k = 1; k + 1 < corners.size(); ++k) {  // fan triangulation of polygons
    mesh_.faces.emplace_back(corners[0], corners[k], corners[k + 1]);
    if (roles.present[kRoi]) mesh_.face_roi.push_back(static_cast<int>(instance.scalar[kRoi]));
    if (roles.present[kVisible]) mesh_.face_visible.push_back(instance.scalar[kVisible] != 0);
  }
  return absl::OkStatus();
}

absl::Status MeshParser::CheckRequired(int vertex_element, int face_element) const {
  if (vertex_element < 0) return Error("PLY file has no 'vertex' element");
  const ElementRoles roles = AssignRoles(header_.elements[vertex_element]);
  for (Role role : {kX, kY, kZ}) {
    if (!roles.present[role]) return Error("PLY vertex element lacks scalar property x, y or z");
  }
  if (face_element >= 0 && !AssignRoles(header_.elements[face_element]).present[kIndices]) {
    return Error("PLY face element has no 'vertex_indices' list");
  }
  return absl::OkStatus();
}

absl::StatusOr<TriangleMesh> MeshParser::Parse() {
  const int vertex_element = header_.FindElement("vertex");
  const int face_element = header_.FindElement("face");
  A3D_RETURN_IF_ERROR(CheckRequired(vertex_element, face_element));
  num_vertices_ = header_.elements[vertex_element].count;
  Instance instance;
  for (int e = 0; e < static_cast<int>(header_.elements.size()); ++e) {
    const ply::Element& element = header_.elements[e];
    const ElementRoles roles = AssignRoles(element);
    // Reserve no more than the body could hold, so a lying header cannot exhaust memory.
    const size_t reserve = std::min<size_t>(element.count, reader_.remaining_bytes());
    if (e == vertex_element) mesh_.vertices.reserve(reserve);
    if (e == face_element) mesh_.faces.reserve(reserve);
    for (int64_t i = 0; i < element.count; ++i) {
      A3D_RETURN_IF_ERROR(ReadInstance(element, roles, i, &instance));
      if (e == vertex_element) AddVertex(roles, instance);
      if (e == face_element) A3D_RETURN_IF_ERROR(AddFace(roles, instance, i));
    }
  }
  return std::move(mesh_);
}

// ------------------------------------------------------------------ writing

// Appends scalars either as little-endian bytes or as ASCII numbers, one record per line.
class BodyWriter {
 public:
  BodyWriter(bool binary, std::string* out) : binary_(binary), out_(out) {}

  template <typename T>
  void Put(T value) {
    if (binary_) {
      char bytes[sizeof(T)];
      std::memcpy(bytes, &value, sizeof(T));
      if constexpr (std::endian::native != std::endian::little) {
        std::reverse(bytes, bytes + sizeof(T));
      }
      out_->append(bytes, sizeof(T));
      return;
    }
    char text[32];
    const auto result = std::to_chars(text, text + sizeof(text), value);  // round-trip exact
    out_->append(text, result.ptr);
    out_->push_back(' ');
  }

  void EndRecord() {
    if (!binary_ && !out_->empty() && out_->back() == ' ') out_->back() = '\n';
  }

 private:
  bool binary_;
  std::string* out_;
};

std::string PlyHeaderText(const TriangleMesh& mesh, bool binary) {
  std::string header = absl::StrCat(
      "ply\nformat ", binary ? "binary_little_endian" : "ascii", " 1.0\ncomment Attention3D\n",
      "element vertex ", mesh.vertices.size(), "\n",
      "property float x\nproperty float y\nproperty float z\n");
  if (!mesh.vertex_colors.empty()) {
    absl::StrAppend(&header, "property uchar red\nproperty uchar green\nproperty uchar blue\n");
  }
  absl::StrAppend(&header, "element face ", mesh.faces.size(), "\n",
                  "property list uchar int vertex_indices\n");
  if (!mesh.face_roi.empty()) absl::StrAppend(&header, "property int roi_id\n");
  if (!mesh.face_visible.empty()) absl::StrAppend(&header, "property uchar visible\n");
  absl::StrAppend(&header, "end_header\n");
  return header;
}

void AppendBody(const TriangleMesh& mesh, BodyWriter* writer) {
  for (size_t v = 0; v < mesh.vertices.size(); ++v) {
    for (int axis = 0; axis < 3; ++axis) writer->Put<float>(mesh.vertices[v][axis]);
    if (!mesh.vertex_colors.empty()) {
      for (int c = 0; c < 3; ++c) writer->Put<uint8_t>(mesh.vertex_colors[v][c]);
    }
    writer->EndRecord();
  }
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    writer->Put<uint8_t>(3);
    for (int corner = 0; corner < 3; ++corner) writer->Put<int32_t>(mesh.faces[f][corner]);
    if (!mesh.face_roi.empty()) writer->Put<int32_t>(mesh.face_roi[f]);
    if (!mesh.face_visible.empty()) writer->Put<uint8_t>(mesh.face_visible[f] != 0);
    writer->EndRecord();
  }
}

}  // namespace

absl::Status WritePly(const TriangleMesh& mesh, const std::filesystem::path& path,
                      const PlyWriteOptions& options) {
  A3D_RETURN_IF_ERROR(Annotate(ValidateMesh(mesh), absl::StrCat("writing ", path.string())));
  std::string content = PlyHeaderText(mesh, options.binary);
  const size_t bytes_per_record = 3 * 4 + 3 + 1 + 3 * 4 + 4 + 1;
  content.reserve(content.size() + bytes_per_record * (mesh.vertices.size() + mesh.faces.size()));
  BodyWriter writer(options.binary, &content);
  AppendBody(mesh, &writer);
  return WriteFileAtomically(path, content);
}

absl::StatusOr<TriangleMesh> ParsePly(std::string_view content, std::string_view file_name) {
  A3D_ASSIGN_OR_RETURN(const ply::Header header, ply::ParseHeader(content, file_name));
  return MeshParser(header, content.substr(header.body_offset), file_name).Parse();
}

absl::StatusOr<TriangleMesh> ReadPly(const std::filesystem::path& path) {
  A3D_ASSIGN_OR_RETURN(const std::string content, ReadFileToString(path));
  return ParsePly(content, path.string());
}

}  // namespace a3d

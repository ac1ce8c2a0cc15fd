#pragma once
// Reads and writes TriangleMesh as PLY.
//
// Written: binary little-endian;
//   element vertex: float x y z [uchar red green blue]
//   element face:   list uchar int vertex_indices [int roi_id] [uchar visible]
// Read: ASCII, binary little- and big-endian. Vertex x y z and colours red green blue of any
// scalar type (float colours in [0, 1] are scaled to 0..255), face `vertex_indices` (or
// `vertex_index`) lists of any integer type, polygons fan-triangulated, optional roi_id and
// visible. Other properties and elements are skipped, so Open3D, MeshLab and CloudCompare
// files load. Errors name the file and the element and index at fault.

#include <filesystem>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/mesh/triangle_mesh.h"

namespace a3d {

struct PlyWriteOptions {
  bool binary = true;  // false: ASCII (human-readable, for debugging and small fixtures)
};

// Validates the mesh (ValidateMesh), then writes it atomically (temporary file + rename).
absl::Status WritePly(const TriangleMesh& mesh, const std::filesystem::path& path,
                      const PlyWriteOptions& options = {});

absl::StatusOr<TriangleMesh> ReadPly(const std::filesystem::path& path);

// ReadPly on file content already in memory; `file_name` is used in messages.
absl::StatusOr<TriangleMesh> ParsePly(std::string_view content, std::string_view file_name);

}  // namespace a3d

#pragma once
// The compact form of a mesh that the server serves and web viewers load: glTF 2.0 binary
// (.glb), written with tinygltf. One mesh, one primitive of indexed triangles: POSITION
// (float32 VEC3, with the min/max glTF requires), COLOR_0 (normalized uint8 VEC3) when the
// mesh has vertex colours, indices uint32. Coordinates are the mesh's own (metres, the map
// frame); glTF's +Y-up convention is not imposed, so viewers may show the map lying on its
// side, but every point is where the PLY has it.

#include <filesystem>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/mesh/triangle_mesh.h"

namespace a3d {

// Validates the mesh (ValidateMesh), then writes it atomically. InvalidArgument for an empty
// mesh (glTF cannot hold an accessor of zero elements with bounds).
absl::Status WriteGlb(const TriangleMesh& mesh, const std::filesystem::path& path);

// Reads back a .glb written by WriteGlb (positions, colours, triangles; for tests and tools).
// DataLoss naming the file when it is not such a file.
absl::StatusOr<TriangleMesh> ReadGlb(const std::filesystem::path& path);

}  // namespace a3d

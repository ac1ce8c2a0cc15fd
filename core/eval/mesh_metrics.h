#pragma once
// Reconstructed surface against the true scene (docs/evaluation.md, "Mesh"):
//  - accuracy: distance from each reconstructed vertex to the true surface (exact
//    point-triangle distance), reported as mean (the headline), median, RMS and max;
//  - completeness: the share of the true visible surface (faces with visible = 1; all faces
//    when the mesh has no visibility) within `completeness_threshold_m` of the
//    reconstruction, measured on area-weighted samples every `sample_spacing_m`.

#include <cstdint>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/eval/alignment.h"
#include "core/eval/statistics.h"
#include "core/mesh/triangle_mesh.h"
#include "core/raycast/raycast_scene.h"

namespace a3d {

struct MeshMetricsOptions {
  double sample_spacing_m = 0.01;
  double completeness_threshold_m = 0.02;
  uint32_t seed = 1;  // of the surface sampling
  absl::Status Validate() const;
};

struct MeshMetrics {
  int64_t reconstructed_vertices = 0;
  int64_t reconstructed_faces = 0;
  SampleSummary accuracy_m;            // vertex -> true surface
  double visible_area_m2 = 0.0;        // of the true surface
  int64_t completeness_samples = 0;
  int64_t completeness_covered = 0;
  double completeness = 0.0;           // covered / samples (0 without samples)
};

// The mesh with every vertex mapped by `target_from_source`.
TriangleMesh TransformMesh(const TriangleMesh& mesh, const SimilarityTransform& target_from_source);

// `reconstructed` must already be in the true world frame (TransformMesh); `truth_scene`
// holds `truth`'s geometry.
absl::StatusOr<MeshMetrics> ComputeMeshMetrics(const TriangleMesh& reconstructed,
                                               const TriangleMesh& truth,
                                               const RaycastScene& truth_scene,
                                               const MeshMetricsOptions& options = {});

}  // namespace a3d

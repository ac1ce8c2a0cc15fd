#pragma once
// Reconstructed surface against the true scene (docs/evaluation.md, "Mesh"):
//  - accuracy: distance from each reconstructed vertex to the true surface (exact
//    point-triangle distance), reported as mean (the headline), median, RMS and max;
//  - completeness: the share of the reference surface within `completeness_threshold_m` of
//    the reconstruction, measured on area-weighted samples every `sample_spacing_m`. The
//    reference is the true surface the scan's depth sensor measured (ObservedSurface) when
//    one is given, else the faces with visible = 1 (all faces when the mesh has no flags).

#include <cstdint>
#include <optional>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/eval/alignment.h"
#include "core/eval/observed_surface.h"
#include "core/eval/statistics.h"
#include "core/mesh/triangle_mesh.h"
#include "core/raycast/raycast_scene.h"

namespace a3d {

struct MeshMetricsOptions {
  double sample_spacing_m = 0.01;
  double completeness_threshold_m = 0.02;
  uint32_t seed = 1;  // of the surface sampling
  bool keep_uncovered_samples = false;  // fill MeshMetrics::uncovered_samples_world
  absl::Status Validate() const;
};

struct MeshMetrics {
  int64_t reconstructed_vertices = 0;
  int64_t reconstructed_faces = 0;
  SampleSummary accuracy_m;            // vertex -> true surface
  // "scan-observed" (ObservedSurface) or "visible faces" (the face flags).
  const char* reference_surface = "visible faces";
  double reference_area_m2 = 0.0;      // of the true surface completeness is measured on
  int64_t completeness_samples = 0;    // samples of the reference surface
  int64_t completeness_covered = 0;
  double completeness = 0.0;           // covered / samples (0 without samples)
  // The same on the reference samples that lie on ROI faces (the package fronts gaze is
  // mapped onto); nullopt when none does.
  int64_t roi_samples = 0;
  int64_t roi_covered = 0;
  std::optional<double> completeness_roi_faces;
  // The reference samples farther than the threshold from the reconstruction (where the
  // mesh is incomplete), when MeshMetricsOptions::keep_uncovered_samples.
  std::vector<Eigen::Vector3f> uncovered_samples_world;
};

// The mesh with every vertex mapped by `target_from_source`.
TriangleMesh TransformMesh(const TriangleMesh& mesh, const SimilarityTransform& target_from_source);

// `reconstructed` must already be in the true world frame (TransformMesh); `truth_scene`
// holds `truth`'s geometry; `observed` (optional) is the part of it the scan measured.
absl::StatusOr<MeshMetrics> ComputeMeshMetrics(const TriangleMesh& reconstructed,
                                               const TriangleMesh& truth,
                                               const RaycastScene& truth_scene,
                                               const MeshMetricsOptions& options = {},
                                               const ObservedSurface* observed = nullptr);

}  // namespace a3d

#include "core/eval/mesh_metrics.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "core/util/status.h"

namespace a3d {
namespace {

// The faces of `mesh` with visible = 1 (all faces when the mesh has no visibility flags).
TriangleMesh VisibleSurface(const TriangleMesh& mesh) {
  TriangleMesh visible;
  visible.vertices = mesh.vertices;
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    if (mesh.face_visible.empty() || mesh.face_visible[f] != 0) visible.faces.push_back(mesh.faces[f]);
  }
  return visible;
}

// Samples of all of `truth` that `observed` holds; `area_m2` = their share of the area.
std::vector<Eigen::Vector3f> ObservedSamples(const TriangleMesh& truth, const ObservedSurface& observed,
                                             const MeshMetricsOptions& options, double* area_m2) {
  std::vector<Eigen::Vector3f> samples = SampleSurface(truth, options.sample_spacing_m, options.seed, nullptr);
  const size_t all_samples = samples.size();
  samples.erase(std::remove_if(samples.begin(), samples.end(),
                               [&](const Eigen::Vector3f& p_world) { return !observed.Observed(p_world); }),
                samples.end());
  *area_m2 = all_samples == 0 ? 0.0 : SurfaceArea(truth) * samples.size() / all_samples;
  return samples;
}

SampleSummary AccuracyM(const TriangleMesh& reconstructed, const RaycastScene& truth_scene) {
  std::vector<double> distances;
  distances.reserve(reconstructed.vertices.size());
  for (const Eigen::Vector3f& p_world : reconstructed.vertices) {
    distances.push_back(truth_scene.Closest(p_world).distance_m);
  }
  return Summarize(std::move(distances));
}

}  // namespace

absl::Status MeshMetricsOptions::Validate() const {
  if (!(sample_spacing_m > 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("sample_spacing_m must be > 0, got ", sample_spacing_m));
  }
  if (!(completeness_threshold_m >= 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("completeness_threshold_m must be >= 0, got ", completeness_threshold_m));
  }
  return absl::OkStatus();
}

TriangleMesh TransformMesh(const TriangleMesh& mesh, const SimilarityTransform& target_from_source) {
  TriangleMesh transformed = mesh;
  for (Eigen::Vector3f& p : transformed.vertices) {
    p = (target_from_source * p.cast<double>()).cast<float>();
  }
  return transformed;
}

absl::StatusOr<MeshMetrics> ComputeMeshMetrics(const TriangleMesh& reconstructed,
                                               const TriangleMesh& truth,
                                               const RaycastScene& truth_scene,
                                               const MeshMetricsOptions& options,
                                               const ObservedSurface* observed) {
  A3D_RETURN_IF_ERROR(options.Validate());
  A3D_RETURN_IF_ERROR(Annotate(ValidateMesh(reconstructed), "reconstructed mesh"));
  MeshMetrics metrics;
  metrics.reconstructed_vertices = static_cast<int64_t>(reconstructed.vertices.size());
  metrics.reconstructed_faces = static_cast<int64_t>(reconstructed.faces.size());
  if (truth_scene.num_faces() > 0) metrics.accuracy_m = AccuracyM(reconstructed, truth_scene);

  std::vector<Eigen::Vector3f> samples;
  if (observed == nullptr) {
    const TriangleMesh visible = VisibleSurface(truth);
    metrics.reference_area_m2 = SurfaceArea(visible);
    samples = SampleSurface(visible, options.sample_spacing_m, options.seed, nullptr);
  } else {
    metrics.reference_surface = "scan-observed";
    samples = ObservedSamples(truth, *observed, options, &metrics.reference_area_m2);
  }
  A3D_ASSIGN_OR_RETURN(const std::unique_ptr<RaycastScene> reconstructed_scene,
                       RaycastScene::Create(reconstructed));
  const float threshold_m = static_cast<float>(options.completeness_threshold_m);
  for (const Eigen::Vector3f& p_world : samples) {
    if (reconstructed_scene->Closest(p_world, threshold_m).found()) {
      ++metrics.completeness_covered;
    } else if (options.keep_uncovered_samples) {
      metrics.uncovered_samples_world.push_back(p_world);
    }
  }
  metrics.completeness_samples = static_cast<int64_t>(samples.size());
  if (!samples.empty()) {
    metrics.completeness =
        static_cast<double>(metrics.completeness_covered) / metrics.completeness_samples;
  }
  return metrics;
}

}  // namespace a3d

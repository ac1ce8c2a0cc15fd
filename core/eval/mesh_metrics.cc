#include "core/eval/mesh_metrics.h"

#include <algorithm>
#include <thread>

#include "absl/strings/str_cat.h"
#include "core/util/status.h"

namespace a3d {
namespace {

// Samples of the reference surface, and whether each lies on a face of an ROI.
struct ReferenceSamples {
  std::vector<Eigen::Vector3f> points_world;
  std::vector<uint8_t> on_roi_face;
  double area_m2 = 0.0;
};

bool IsRoiFace(const TriangleMesh& truth, int face) {
  return !truth.face_roi.empty() && truth.face_roi[face] >= 0;
}

// The faces of `truth` with visible = 1 (all faces when the mesh has no visibility flags).
ReferenceSamples VisibleFaceSamples(const TriangleMesh& truth, const MeshMetricsOptions& options) {
  TriangleMesh visible;
  visible.vertices = truth.vertices;
  std::vector<int> truth_face_of;  // of each face of `visible`
  for (size_t f = 0; f < truth.faces.size(); ++f) {
    if (truth.face_visible.empty() || truth.face_visible[f] != 0) {
      visible.faces.push_back(truth.faces[f]);
      truth_face_of.push_back(static_cast<int>(f));
    }
  }
  ReferenceSamples samples;
  samples.area_m2 = SurfaceArea(visible);
  std::vector<int> face_of_sample;
  samples.points_world = SampleSurface(visible, options.sample_spacing_m, options.seed, &face_of_sample);
  for (int face : face_of_sample) samples.on_roi_face.push_back(IsRoiFace(truth, truth_face_of[face]));
  return samples;
}

// The samples of all of `truth` that `observed` holds; the area is their share of it.
ReferenceSamples ObservedSamples(const TriangleMesh& truth, const ObservedSurface& observed,
                                 const MeshMetricsOptions& options) {
  std::vector<int> face_of_sample;
  const std::vector<Eigen::Vector3f> all = SampleSurface(truth, options.sample_spacing_m, options.seed, &face_of_sample);
  ReferenceSamples samples;
  for (size_t i = 0; i < all.size(); ++i) {
    if (!observed.Observed(all[i])) continue;
    samples.points_world.push_back(all[i]);
    samples.on_roi_face.push_back(IsRoiFace(truth, face_of_sample[i]));
  }
  samples.area_m2 = all.empty() ? 0.0 : SurfaceArea(truth) * samples.points_world.size() / all.size();
  return samples;
}

// Calls body(i) for i in [0, count), split into contiguous ranges over the hardware
// threads (the distance queries are const and thread-safe).
template <typename Body>
void ParallelForIndex(size_t count, const Body& body) {
  const size_t threads = std::clamp<size_t>(std::thread::hardware_concurrency(), 1, std::max<size_t>(1, count / 4096));
  const auto run = [&](size_t t) {
    for (size_t i = count * t / threads; i < count * (t + 1) / threads; ++i) body(i);
  };
  std::vector<std::thread> pool;
  for (size_t t = 1; t < threads; ++t) pool.emplace_back(run, t);
  run(0);
  for (std::thread& thread : pool) thread.join();
}

SampleSummary AccuracyM(const TriangleMesh& reconstructed, const RaycastScene& truth_scene) {
  std::vector<double> distances(reconstructed.vertices.size());
  ParallelForIndex(distances.size(), [&](size_t i) {
    distances[i] = truth_scene.Closest(reconstructed.vertices[i]).distance_m;
  });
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

  ReferenceSamples reference;
  if (observed == nullptr) {
    reference = VisibleFaceSamples(truth, options);
  } else {
    metrics.reference_surface = "scan-observed";
    reference = ObservedSamples(truth, *observed, options);
  }
  metrics.reference_area_m2 = reference.area_m2;
  A3D_ASSIGN_OR_RETURN(const std::unique_ptr<RaycastScene> reconstructed_scene,
                       RaycastScene::Create(reconstructed));
  const float threshold_m = static_cast<float>(options.completeness_threshold_m);
  const std::vector<Eigen::Vector3f>& samples = reference.points_world;
  std::vector<uint8_t> covered_of(samples.size());
  ParallelForIndex(samples.size(), [&](size_t i) {
    covered_of[i] = reconstructed_scene->Closest(samples[i], threshold_m).found();
  });
  for (size_t i = 0; i < samples.size(); ++i) {
    const bool covered = covered_of[i] != 0;
    metrics.completeness_covered += covered;
    if (reference.on_roi_face[i]) {
      ++metrics.roi_samples;
      metrics.roi_covered += covered;
    }
    if (!covered && options.keep_uncovered_samples) metrics.uncovered_samples_world.push_back(samples[i]);
  }
  metrics.completeness_samples = static_cast<int64_t>(samples.size());
  if (!samples.empty()) {
    metrics.completeness =
        static_cast<double>(metrics.completeness_covered) / metrics.completeness_samples;
  }
  if (metrics.roi_samples > 0) {
    metrics.completeness_roi_faces = static_cast<double>(metrics.roi_covered) / metrics.roi_samples;
  }
  return metrics;
}

}  // namespace a3d

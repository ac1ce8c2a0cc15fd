// Fusion speed, memory and accuracy on one scan: TSDF integration per frame (images read
// beforehand, so only the fusion is timed), mesh extraction, blocks and swap traffic, peak
// RSS, and optionally the distance to another mesh (--compare: Open3D's, from
// bench/fusion_peer.py) and accuracy / completeness against a true mesh (--truth: a3d-sim's
// scene.ply, with its `visible` face flags). Prints one JSON object.
//
//   build/bench/fusion_bench --scan DIR [--trajectory TUM] [--voxel-size-m 0.01]
//                            [--truncation-m 0.04] [--memory-budget-mb 0] [--threads 2]
//                            [--frame-stride 1] [--max-frames N] [--out-mesh PLY]
//                            [--compare PLY] [--truth PLY]
//
// Poses: --trajectory (TUM), else the scan's own (Open3D's trajectory.log for
// livingroom1_micro, a3d-sim's truth). A plain harness rather than Google Benchmark: one
// fusion is a long stateful run.

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "core/eval/mesh_metrics.h"
#include "core/fusion/tsdf_volume.h"
#include "core/mesh/ply_io.h"
#include "core/raycast/raycast_scene.h"
#include "core/scan/association.h"
#include "core/scan/scan_reader.h"
#include "core/scan/tum_format.h"
#include "core/util/logging.h"
#include "bench/bench_stats.h"

namespace {

using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

using ::a3d::bench::Median;

double PeakRssMib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;
}

json Summary(const a3d::SampleSummary& s) {
  return {{"mean", s.mean}, {"median", s.median}, {"rms", s.rms}, {"max", s.max}, {"count", s.count}};
}

int Fail(const absl::Status& status) {
  std::cerr << "fusion_bench: " << status.message() << "\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  a3d::InitLoggingFromEnvironment();
  CLI::App app{"fusion_bench: TSDF fusion speed, memory and accuracy on one scan"};
  std::string scan_dir, trajectory_path, out_mesh, compare_path, truth_path;
  a3d::fusion::TsdfOptions options;
  double budget_mb = 0;
  int frame_stride = 1, max_frames = 0, min_component_faces = 0;
  float min_weight = 0;
  bool unit_weights = false;
  app.add_option("--scan", scan_dir, "Scan folder")->required();
  app.add_option("--trajectory", trajectory_path, "TUM poses (default: the scan's own trajectory)");
  app.add_option("--voxel-size-m", options.voxel_size_m, "Voxel size");
  app.add_option("--truncation-m", options.truncation_m, "Truncation distance");
  app.add_option("--max-depth-m", options.max_depth_m, "Ignore depth beyond this");
  app.add_option("--memory-budget-mb", budget_mb, "Resident block budget (0: unlimited)");
  app.add_option("--threads", options.threads, "Integration threads");
  app.add_option("--frame-stride", frame_stride, "Integrate every n-th frame")->check(CLI::Range(1, 1000));
  app.add_option("--max-frames", max_frames, "Integrate at most this many frames (0: all)");
  app.add_option("--min-component-faces", min_component_faces, "Drop smaller connected components");
  app.add_option("--min-weight", min_weight, "Voxels below this weight take no part in the mesh");
  app.add_flag("--unit-weights", unit_weights, "Weight 1 per depth sample (no depth noise weighting), as Open3D");
  app.add_option("--out-mesh", out_mesh, "Write our mesh here (PLY)");
  app.add_option("--compare", compare_path, "Another mesh (PLY) to measure the distance to");
  app.add_option("--truth", truth_path, "True mesh (PLY) for accuracy and completeness");
  CLI11_PARSE(app, argc, argv);
  options.depth_noise_weighting = !unit_weights;

  absl::StatusOr<a3d::RgbdScan> scan = a3d::ReadScan(scan_dir);
  if (!scan.ok()) return Fail(scan.status());
  std::vector<a3d::TimedPose> trajectory = scan->trajectory;
  if (!trajectory_path.empty()) {
    absl::StatusOr<std::vector<a3d::TimedPose>> read = a3d::ReadTumTrajectory(trajectory_path);
    if (!read.ok()) return Fail(read.status());
    trajectory = *read;
  }
  if (trajectory.empty()) return Fail(absl::FailedPreconditionError("no poses: give --trajectory"));
  const std::vector<std::optional<a3d::Rigid3d>> poses = a3d::PosesOfFrames(scan->frames, trajectory, 10'000'000);
  const std::string swap_dir = (std::filesystem::temp_directory_path() / ("a3d_fusion_bench_" + std::to_string(getpid()))).string();
  options.memory_budget_bytes = static_cast<int64_t>(budget_mb * 1024 * 1024);
  if (options.memory_budget_bytes > 0) options.swap_dir = swap_dir;
  absl::StatusOr<std::unique_ptr<a3d::fusion::TsdfVolume>> volume = a3d::fusion::TsdfVolume::Create(options);
  if (!volume.ok()) return Fail(volume.status());

  std::vector<double> integrate_ms;
  double read_s = 0;
  for (size_t i = 0; i < scan->frames.size(); i += frame_stride) {
    if (max_frames > 0 && static_cast<int>(integrate_ms.size()) >= max_frames) break;
    const a3d::RgbdFrame& frame = scan->frames[i];
    const std::optional<a3d::Rigid3d>& pose = poses[i];
    if (!pose) continue;
    const auto read_start = Clock::now();
    absl::StatusOr<a3d::features::DepthImage> depth =
        a3d::features::ReadDepthImage(scan->root / frame.depth_path, scan->depth_scale);
    if (!depth.ok()) return Fail(depth.status());
    absl::StatusOr<a3d::fusion::RgbImage> rgb = a3d::fusion::ReadRgbImage(scan->root / frame.rgb_path);
    if (!rgb.ok()) return Fail(rgb.status());
    const auto start = Clock::now();
    read_s += std::chrono::duration<double>(start - read_start).count();
    const absl::Status integrated = (*volume)->Integrate(*depth, &*rgb, scan->camera, *pose);
    if (!integrated.ok()) return Fail(integrated);
    integrate_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
  }
  const double rss_after_integration = PeakRssMib();
  const auto extract_start = Clock::now();
  a3d::fusion::MeshExtractionOptions extraction;
  extraction.min_component_faces = min_component_faces;
  extraction.min_weight = min_weight;
  absl::StatusOr<a3d::TriangleMesh> mesh = (*volume)->ExtractMesh(extraction);
  if (!mesh.ok()) return Fail(mesh.status());
  const double extract_s = std::chrono::duration<double>(Clock::now() - extract_start).count();
  const a3d::fusion::TsdfStats stats = (*volume)->stats();
  double total_ms = 0;
  for (double ms : integrate_ms) total_ms += ms;
  json out = {{"scan", scan_dir},
              {"poses", trajectory_path.empty() ? scan->trajectory_source : trajectory_path},
              {"voxel_size_m", options.voxel_size_m},
              {"truncation_m", options.truncation_m},
              {"threads", options.threads},
              {"frames_integrated", integrate_ms.size()},
              {"integrate_ms_per_frame_median", Median(integrate_ms)},
              {"integrate_ms_per_frame_mean", integrate_ms.empty() ? 0 : total_ms / integrate_ms.size()},
              {"image_read_s", read_s},
              {"extract_s", extract_s},
              {"vertices", mesh->vertices.size()},
              {"faces", mesh->faces.size()},
              {"blocks", stats.blocks},
              {"memory_budget_mib", budget_mb},
              {"blocks_swapped_out", stats.blocks_written},
              {"blocks_reloaded", stats.blocks_read},
              {"peak_block_mib", stats.peak_resident_bytes / (1024.0 * 1024.0)},
              {"peak_rss_mib_after_integration", rss_after_integration},
              {"peak_rss_mib", PeakRssMib()}};
  if (!out_mesh.empty()) {
    const absl::Status written = a3d::WritePly(*mesh, out_mesh);
    if (!written.ok()) return Fail(written);
  }
  // Distances between meshes: vertices of ours to the other surface (accuracy) and samples of
  // the other surface within 2 cm of ours (completeness).
  auto compare = [&](const std::string& path, const char* key) -> absl::Status {
    absl::StatusOr<a3d::TriangleMesh> other = a3d::ReadPly(path);
    if (!other.ok()) return other.status();
    absl::StatusOr<std::unique_ptr<a3d::RaycastScene>> scene = a3d::RaycastScene::Create(*other);
    if (!scene.ok()) return scene.status();
    absl::StatusOr<a3d::MeshMetrics> metrics = a3d::ComputeMeshMetrics(*mesh, *other, **scene);
    if (!metrics.ok()) return metrics.status();
    out[key] = {{"mesh", path},
                {"vertices", other->vertices.size()},
                {"faces", other->faces.size()},
                {"accuracy_m", Summary(metrics->accuracy_m)},
                {"completeness", metrics->completeness}};
    return absl::OkStatus();
  };
  if (!compare_path.empty()) {
    if (absl::Status s = compare(compare_path, "compare"); !s.ok()) return Fail(s);
  }
  if (!truth_path.empty()) {
    if (absl::Status s = compare(truth_path, "truth"); !s.ok()) return Fail(s);
  }
  std::error_code error;
  std::filesystem::remove_all(swap_dir, error);
  std::cout << out.dump(2) << std::endl;
  return 0;
}

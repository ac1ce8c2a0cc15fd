#include "workers/fuse_mesh_stage.h"

#include <algorithm>
#include <chrono>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/mesh/gltf_io.h"
#include "core/mesh/ply_io.h"
#include "core/scan/association.h"
#include "core/scan/scan_reader.h"
#include "core/scan/tum_format.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d::workers {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {


constexpr int64_t kMaxPoseDifferenceNs = 10'000'000;  // a frame takes a pose within 10 ms (TUM)

absl::StatusOr<double> DoubleParameter(const json& parameters, const std::string& key, double default_value) {
  if (!parameters.contains(key)) return default_value;
  const json& value = parameters[key];
  double number = 0;
  if (value.is_number()) {
    number = value.get<double>();
  } else if (!value.is_string() || !absl::SimpleAtod(value.get<std::string>(), &number)) {
    return absl::InvalidArgumentError(absl::StrCat("parameter '", key, "' must be a number, got ", value.dump()));
  }
  if (!std::isfinite(number)) return absl::InvalidArgumentError(absl::StrCat("parameter '", key, "' must be finite"));
  return number;
}

struct PoseSource {
  std::vector<TimedPose> trajectory;
  std::string description;
};

absl::StatusOr<PoseSource> FindPoses(const StageContext& context, const FuseMeshParameters& parameters,
                                     const RgbdScan& scan) {
  if (const auto input = context.input_files.find("trajectory"); input != context.input_files.end()) {
    A3D_ASSIGN_OR_RETURN(std::vector<TimedPose> trajectory, ReadTumTrajectory(input->second));
    return PoseSource{std::move(trajectory), "the model's trajectory (job input)"};
  }
  if (!parameters.trajectory.empty()) {
    fs::path path = parameters.trajectory;
    if (path.is_relative()) path = context.input_dir / path;
    A3D_ASSIGN_OR_RETURN(std::vector<TimedPose> trajectory, ReadTumTrajectory(path));
    return PoseSource{std::move(trajectory), path.string()};
  }
  if (!scan.trajectory.empty()) return PoseSource{scan.trajectory, absl::StrCat("the scan's ", scan.trajectory_source)};
  return absl::FailedPreconditionError(
      "fuse-mesh needs camera poses: the scan has no trajectory; run build-model first (the server then passes its "
      "trajectory) or give --param trajectory=FILE (TUM)");
}

// The free-space carve's parameters; its depth range is the fusion's.
absl::Status ReadFreeSpaceParameters(const json& parameters, FuseMeshParameters* out) {
  fusion::FreeSpaceOptions& free = out->free_space_options;
  A3D_ASSIGN_OR_RETURN(out->free_space, BoolParameter(parameters, "free_space", out->free_space));
  A3D_ASSIGN_OR_RETURN(free.cell_size_m, DoubleParameterIn(parameters, "free_space_cell_m", free.cell_size_m, 0.005, 0.5));
  A3D_ASSIGN_OR_RETURN(free.pixel_stride, IntParameterIn(parameters, "free_space_pixel_stride", free.pixel_stride, 1, 64));
  A3D_ASSIGN_OR_RETURN(out->free_space_frame_stride,
                       IntParameterIn(parameters, "free_space_frame_stride", out->free_space_frame_stride, 1, 1000));
  free.min_depth_m = out->tsdf.min_depth_m;
  free.max_depth_m = out->tsdf.max_depth_m;
  return absl::OkStatus();
}

json FreeSpaceJson(const FuseMeshParameters& parameters, const fusion::FreeSpaceGrid& grid) {
  if (!parameters.free_space) return {{"written", false}};
  return {{"written", true},
          {"cell_size_m", grid.cell_size_m()},
          {"pixel_stride", parameters.free_space_options.pixel_stride},
          {"frame_stride", parameters.free_space_frame_stride},
          {"surface_margin_m", parameters.free_space_options.surface_margin_m},
          {"free_cells", grid.free_cells()},
          {"free_volume_m3", grid.free_cells() * std::pow(grid.cell_size_m(), 3)},
          {"blocks", grid.blocks()}};
}

}  // namespace

absl::StatusOr<FuseMeshParameters> FuseMeshParametersFrom(const json& parameters) {
  A3D_RETURN_IF_ERROR(CheckParameterKeys(parameters, {"voxel_size_m", "truncation_m", "max_depth_m", "memory_budget_mb",
                                                      "min_component_faces", "frame_stride", "threads", "trajectory",
                                                      "depth_noise_weighting", "free_space", "free_space_cell_m",
                                                      "free_space_pixel_stride", "free_space_frame_stride"}));
  FuseMeshParameters out;
  A3D_ASSIGN_OR_RETURN(out.tsdf.voxel_size_m, DoubleParameter(parameters, "voxel_size_m", 0.01));
  A3D_ASSIGN_OR_RETURN(out.tsdf.truncation_m, DoubleParameter(parameters, "truncation_m", 4 * out.tsdf.voxel_size_m));
  A3D_ASSIGN_OR_RETURN(out.tsdf.max_depth_m, DoubleParameter(parameters, "max_depth_m", out.tsdf.max_depth_m));
  A3D_ASSIGN_OR_RETURN(out.tsdf.depth_noise_weighting,
                       BoolParameter(parameters, "depth_noise_weighting", out.tsdf.depth_noise_weighting));
  A3D_ASSIGN_OR_RETURN(const double budget_mb, DoubleParameter(parameters, "memory_budget_mb", 1024));
  if (budget_mb < 0) return absl::InvalidArgumentError("parameter 'memory_budget_mb' must be >= 0 (0: unlimited)");
  out.tsdf.memory_budget_bytes = static_cast<int64_t>(budget_mb * 1024 * 1024);
  A3D_ASSIGN_OR_RETURN(const int64_t min_faces, IntParameter(parameters, "min_component_faces", 50));
  A3D_ASSIGN_OR_RETURN(const int64_t stride, IntParameter(parameters, "frame_stride", 1));
  A3D_ASSIGN_OR_RETURN(const int64_t threads, IntParameter(parameters, "threads", 2));
  if (min_faces < 0) return absl::InvalidArgumentError("parameter 'min_component_faces' must be >= 0");
  if (stride < 1 || stride > 1000) return absl::InvalidArgumentError("parameter 'frame_stride' must be in [1, 1000]");
  if (threads < 1 || threads > 64) return absl::InvalidArgumentError("parameter 'threads' must be in [1, 64]");
  out.extraction.min_component_faces = static_cast<int>(min_faces);
  out.frame_stride = static_cast<int>(stride);
  out.tsdf.threads = static_cast<int>(threads);
  A3D_ASSIGN_OR_RETURN(out.trajectory, StringParameter(parameters, "trajectory", ""));
  A3D_RETURN_IF_ERROR(ReadFreeSpaceParameters(parameters, &out));
  return out;
}

absl::StatusOr<StageResult> RunFuseMesh(const StageContext& context) {
  A3D_ASSIGN_OR_RETURN(FuseMeshParameters parameters, FuseMeshParametersFrom(context.parameters));
  if (!context.subject_kind.empty() && context.subject_kind != "scan") {
    return absl::InvalidArgumentError(absl::StrCat("fuse-mesh works on a scan, not a ", context.subject_kind));
  }
  const auto start = StageClock::now();
  context.progress.Report(0.0, "reading the scan");
  A3D_ASSIGN_OR_RETURN(const RgbdScan scan, ReadScan(context.input_dir));
  A3D_ASSIGN_OR_RETURN(const PoseSource poses, FindPoses(context, parameters, scan));
  const std::vector<std::optional<Rigid3d>> frame_poses = PosesOfFrames(scan.frames, poses.trajectory, kMaxPoseDifferenceNs);
  std::vector<size_t> frames;
  for (size_t i = 0; i < scan.frames.size(); i += parameters.frame_stride) {
    if (frame_poses[i]) frames.push_back(i);
  }
  if (frames.empty()) {
    return absl::FailedPreconditionError(absl::StrCat("no scan frame has a pose in ", poses.description,
                                                      " (poses are matched to frames within 10 ms)"));
  }
  // Blocks over the budget swap to a scratch folder inside the output, removed at the end.
  const fs::path swap_dir = context.output_dir / "swap";
  if (parameters.tsdf.memory_budget_bytes > 0) parameters.tsdf.swap_dir = swap_dir;
  A3D_ASSIGN_OR_RETURN(std::unique_ptr<fusion::TsdfVolume> volume, fusion::TsdfVolume::Create(parameters.tsdf));

  fusion::FreeSpaceGrid free_space(parameters.free_space_options);
  double integrate_s = 0, read_s = 0, carve_s = 0;
  for (size_t n = 0; n < frames.size(); ++n) {
    const RgbdFrame& frame = scan.frames[frames[n]];
    A3D_RETURN_IF_ERROR(context.progress.CheckCancelled("fuse-mesh"));
    context.progress.Report(0.9 * static_cast<double>(n) / frames.size(),
                            absl::StrFormat("integrating frame %d of %d", n + 1, frames.size()));
    const auto read_start = StageClock::now();
    A3D_ASSIGN_OR_RETURN(const features::DepthImage depth,
                         features::ReadDepthImage(scan.root / frame.depth_path, scan.depth_scale));
    A3D_ASSIGN_OR_RETURN(const fusion::RgbImage rgb, fusion::ReadRgbImage(scan.root / frame.rgb_path));
    const auto integrate_start = StageClock::now();
    read_s += std::chrono::duration<double>(integrate_start - read_start).count();
    absl::Status integrated = volume->Integrate(depth, &rgb, scan.camera, *frame_poses[frames[n]]);
    if (!integrated.ok()) return Annotate(integrated, absl::StrCat("integrating ", frame.depth_path));
    integrate_s += SecondsSince(integrate_start);
    if (parameters.free_space && n % parameters.free_space_frame_stride == 0) {
      const auto carve_start = StageClock::now();
      A3D_RETURN_IF_ERROR(Annotate(free_space.Carve(depth, scan.camera, *frame_poses[frames[n]]),
                                   absl::StrCat("carving free space from ", frame.depth_path)));
      carve_s += SecondsSince(carve_start);
    }
  }
  context.progress.Report(0.9, "extracting the mesh");
  const auto extract_start = StageClock::now();
  A3D_ASSIGN_OR_RETURN(const TriangleMesh mesh, volume->ExtractMesh(parameters.extraction));
  const double extract_s = SecondsSince(extract_start);
  if (mesh.faces.empty()) {
    return absl::FailedPreconditionError(absl::StrCat("the fused volume holds no surface (", frames.size(),
                                                      " frames integrated): check depth scale and poses"));
  }
  context.progress.Report(0.97, "writing the mesh");
  A3D_RETURN_IF_ERROR(WritePly(mesh, context.output_dir / "mesh.ply"));
  A3D_RETURN_IF_ERROR(WriteGlb(mesh, context.output_dir / "mesh.glb"));
  if (parameters.free_space) A3D_RETURN_IF_ERROR(free_space.Write(context.output_dir / "free_space.bin"));
  std::error_code error;
  fs::remove_all(swap_dir, error);

  const fusion::TsdfStats stats = volume->stats();
  json report = {{"frames", scan.frames.size()},
                 {"frames_integrated", frames.size()},
                 {"poses", poses.description},
                 {"voxel_size_m", parameters.tsdf.voxel_size_m},
                 {"truncation_m", parameters.tsdf.truncation_m},
                 {"memory_budget_bytes", parameters.tsdf.memory_budget_bytes},
                 {"blocks", stats.blocks},
                 {"blocks_swapped_out", stats.blocks_written},
                 {"blocks_reloaded", stats.blocks_read},
                 {"peak_block_bytes", stats.peak_resident_bytes},
                 {"vertices", mesh.vertices.size()},
                 {"faces", mesh.faces.size()},
                 {"free_space", FreeSpaceJson(parameters, free_space)},
                 {"timings_s",
                  {{"read", read_s},
                   {"integrate", integrate_s},
                   {"carve_free_space", carve_s},
                   {"extract", extract_s},
                   {"total", SecondsSince(start)}}},
                 {"integrate_ms_per_frame", 1000 * integrate_s / frames.size()}};
  A3D_RETURN_IF_ERROR(WriteFileAtomically(context.output_dir / "report.json", report.dump(2) + "\n"));
  StageResult result;
  result.summary = report;
  result.outputs = {{"mesh", "mesh.ply"}, {"mesh_glb", "mesh.glb"}, {"summary", "report.json"}};
  if (parameters.free_space) result.outputs.emplace_back("free_space", "free_space.bin");
  result.headline = absl::StrFormat("%d of %d frames fused, %d vertices, %d faces, %d blocks (%d swapped out)",
                                    frames.size(), scan.frames.size(), mesh.vertices.size(), mesh.faces.size(),
                                    stats.blocks, stats.blocks_written);
  return result;
}

}  // namespace a3d::workers

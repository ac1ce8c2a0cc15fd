#include "workers/map_gaze_stage.h"

#include <algorithm>
#include <chrono>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/importers/detect.h"
#include "core/mesh/ply_io.h"
#include "core/raycast/raycast_scene.h"
#include "core/scan/tum_format.h"
#include "core/util/file_io.h"
#include "core/util/status.h"
#include "workers/gaze_tables.h"

namespace a3d::workers {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {


// Gaze is mapped in chunks so a long recording reports progress and can be cancelled.
constexpr size_t kSamplesPerChunk = 5000;

absl::Status ReadIvtParameters(const json& p, gaze::IvtOptions* ivt) {
  A3D_ASSIGN_OR_RETURN(ivt->velocity_threshold_deg_s,
                       DoubleParameterIn(p, "ivt_velocity_threshold_deg_s", ivt->velocity_threshold_deg_s, 1, 1000));
  A3D_ASSIGN_OR_RETURN(ivt->velocity_window_ms,
                       DoubleParameterIn(p, "ivt_velocity_window_ms", ivt->velocity_window_ms, 0, 500));
  A3D_ASSIGN_OR_RETURN(ivt->max_gap_fill_ms,
                       DoubleParameterIn(p, "ivt_max_gap_fill_ms", ivt->max_gap_fill_ms, 0, 1000));
  A3D_ASSIGN_OR_RETURN(ivt->merge_adjacent, BoolParameter(p, "ivt_merge_adjacent", ivt->merge_adjacent));
  A3D_ASSIGN_OR_RETURN(ivt->merge_max_gap_ms,
                       DoubleParameterIn(p, "ivt_merge_max_gap_ms", ivt->merge_max_gap_ms, 0, 1000));
  A3D_ASSIGN_OR_RETURN(ivt->merge_max_angle_deg,
                       DoubleParameterIn(p, "ivt_merge_max_angle_deg", ivt->merge_max_angle_deg, 0, 45));
  A3D_ASSIGN_OR_RETURN(ivt->min_duration_ms,
                       DoubleParameterIn(p, "ivt_min_duration_ms", ivt->min_duration_ms, 0, 10000));
  return absl::OkStatus();
}

absl::Status ReadIdtParameters(const json& p, gaze::IdtOptions* idt) {
  A3D_ASSIGN_OR_RETURN(idt->max_dispersion_deg,
                       DoubleParameterIn(p, "idt_max_dispersion_deg", idt->max_dispersion_deg, 0.01, 45));
  A3D_ASSIGN_OR_RETURN(idt->min_duration_ms,
                       DoubleParameterIn(p, "idt_min_duration_ms", idt->min_duration_ms, 0, 10000));
  A3D_ASSIGN_OR_RETURN(idt->max_duration_ms,
                       DoubleParameterIn(p, "idt_max_duration_ms", idt->max_duration_ms, 1, 60000));
  if (idt->max_duration_ms < idt->min_duration_ms) {
    return absl::InvalidArgumentError("parameter 'idt_max_duration_ms' must be at least 'idt_min_duration_ms'");
  }
  return absl::OkStatus();
}

struct Inputs {
  Recording recording;
  Camera camera;
  StageInput mesh_input;
  TriangleMesh mesh;
  std::unique_ptr<RaycastScene> scene;
  StageInput trajectory_input;
  std::vector<TimedPose> trajectory;
  std::optional<StageInput> free_space_input;  // none: every mesh hit is taken as it is
  std::optional<fusion::FreeSpaceGrid> free_space;
  const fusion::FreeSpaceGrid* free_space_or_null() const { return free_space ? &*free_space : nullptr; }
};

absl::Status RequireIncreasing(const std::vector<TimedPose>& trajectory, const StageInput& input) {
  for (size_t i = 1; i < trajectory.size(); ++i) {
    if (trajectory[i].timestamp_ns <= trajectory[i - 1].timestamp_ns) {
      return absl::InvalidArgumentError(absl::StrCat(
          input.description, ": pose ", i + 1, " is not later than the one before (poses must be in time order)"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<Inputs> ReadInputs(const StageContext& context, const MapGazeParameters& parameters) {
  Inputs in;
  A3D_ASSIGN_OR_RETURN(in.recording, ImportRecording(context.input_dir, parameters.format, ImportOptions{}));
  if (!in.recording.scene_camera) {
    return absl::FailedPreconditionError(
        "the recording has no scene camera calibration (recording.json scene_camera): gaze rays need the intrinsics");
  }
  in.camera = *in.recording.scene_camera;
  std::optional<StageInput> mesh = FindStageInput(context, "mesh", parameters.mesh);
  if (!mesh) {
    return absl::FailedPreconditionError(
        "map-gaze needs the mesh: run fuse-mesh first (the server then passes its mesh) or give --param mesh=FILE.ply");
  }
  std::optional<StageInput> trajectory = FindStageInput(context, "trajectory", parameters.trajectory);
  if (!trajectory) {
    return absl::FailedPreconditionError(
        "map-gaze needs the scene camera's poses: run localize-recording first (the server then passes its "
        "trajectory) or give --param trajectory=FILE (TUM)");
  }
  in.mesh_input = *std::move(mesh);
  in.trajectory_input = *std::move(trajectory);
  A3D_ASSIGN_OR_RETURN(in.mesh, ReadPly(in.mesh_input.path));
  if (in.mesh.faces.empty())
    return absl::InvalidArgumentError(absl::StrCat(in.mesh_input.description, ": the mesh has no faces"));
  absl::StatusOr<std::unique_ptr<RaycastScene>> scene = RaycastScene::Create(in.mesh);
  if (!scene.ok()) return Annotate(scene.status(), in.mesh_input.description);
  in.scene = *std::move(scene);
  A3D_ASSIGN_OR_RETURN(in.trajectory, ReadTumTrajectory(in.trajectory_input.path));
  A3D_RETURN_IF_ERROR(RequireIncreasing(in.trajectory, in.trajectory_input));
  if (parameters.check_unobserved) in.free_space_input = FindStageInput(context, "free_space", parameters.free_space);
  if (in.free_space_input) {
    absl::StatusOr<fusion::FreeSpaceGrid> grid = fusion::FreeSpaceGrid::Read(in.free_space_input->path);
    if (!grid.ok()) return Annotate(grid.status(), in.free_space_input->description);
    in.free_space = *std::move(grid);
  }
  return in;
}

absl::StatusOr<std::vector<gaze::GazeHit>> MapInChunks(const StageContext& context, const Inputs& in,
                                                       const gaze::GazeMappingOptions& options) {
  const std::vector<GazeSample>& samples = in.recording.gaze;
  std::vector<gaze::GazeHit> hits;
  hits.reserve(samples.size());
  for (size_t first = 0; first < samples.size(); first += kSamplesPerChunk) {
    A3D_RETURN_IF_ERROR(context.progress.CheckCancelled("map-gaze"));
    context.progress.Report(0.1 + 0.6 * static_cast<double>(first) / samples.size(),
                            absl::StrFormat("mapping gaze sample %d of %d", first + 1, samples.size()));
    const std::vector<GazeSample> chunk(samples.begin() + first,
                                        samples.begin() + std::min(samples.size(), first + kSamplesPerChunk));
    for (gaze::GazeHit& hit : gaze::MapGaze(chunk, in.trajectory, in.camera, *in.scene, options, in.free_space_or_null())) {
      hits.push_back(hit);
    }
  }
  return hits;
}

// Samples with a world gaze ray (a hit, or a ray that hit nothing) are valid directions;
// the rest are gaps the fixation filters know how to treat.
std::vector<gaze::DirectionSample> Directions(const std::vector<gaze::GazeHit>& hits) {
  std::vector<gaze::DirectionSample> directions;
  directions.reserve(hits.size());
  for (const gaze::GazeHit& hit : hits) {
    directions.push_back({hit.timestamp_ns, !hit.direction_world.isZero(), hit.direction_world});
  }
  return directions;
}

// The fixation's point is where its mean gaze ray, from the mean eye (camera) position of
// its samples, meets the mesh: a point on the surface with a face, where the mean of the
// sample hits would float between two surfaces for a fixation on an edge.
FixationRow MakeFixationRow(const gaze::Fixation& fixation, const std::vector<gaze::GazeHit>& hits, const Inputs& in,
                            const gaze::GazeMappingOptions& options) {
  FixationRow row;
  row.start_ns = fixation.start_ns;
  row.end_ns = fixation.end_ns;
  row.samples = fixation.last_sample - fixation.first_sample + 1;
  Eigen::Vector3d origin_sum = Eigen::Vector3d::Zero();
  int with_ray = 0;
  for (int i = fixation.first_sample; i <= fixation.last_sample; ++i) {
    if (hits[i].direction_world.isZero()) continue;  // a gap the filter filled
    origin_sum += hits[i].origin_world;
    ++with_ray;
    row.dispersion_deg =
        std::max(row.dispersion_deg, gaze::AngleDeg(hits[i].direction_world, fixation.mean_direction_world));
  }
  if (with_ray == 0) return row;
  const Eigen::Vector3d origin = origin_sum / with_ray;
  const std::optional<gaze::SurfacePoint> surface =
      gaze::CastGazeRay(origin, fixation.mean_direction_world, *in.scene, options, in.free_space_or_null());
  if (!surface) return row;
  row.point_world = origin + surface->distance_m * fixation.mean_direction_world;
  row.face_id = surface->face;
  if (surface->face >= 0 && surface->face < static_cast<int>(in.mesh.face_roi.size())) {
    row.roi_id = in.mesh.face_roi[surface->face];
  }
  return row;
}

json StatusCounts(const std::vector<gaze::GazeHit>& hits) {
  json counts = json::object();
  for (const gaze::GazeHitStatus status :
       {gaze::GazeHitStatus::kHit, gaze::GazeHitStatus::kInvalidSample, gaze::GazeHitStatus::kOutsideImage,
        gaze::GazeHitStatus::kNoPose, gaze::GazeHitStatus::kNoSurface, gaze::GazeHitStatus::kUnobserved}) {
    counts[std::string(gaze::GazeHitStatusName(status))] =
        std::count_if(hits.begin(), hits.end(), [&](const gaze::GazeHit& hit) { return hit.status == status; });
  }
  return counts;
}

// The share of the mesh's vertices (every n-th, up to 10,000) that lie in free cells. Rays
// grazing a surface carve the 2 cm cells it passes through, so a free space of the mesh's
// own scan and poses holds many of them (0.38 on `small`, 0.69 on `paper`); one of another
// frame almost none (0.015 for `paper`'s truth frame against its model's).
double MeshShareInFreeSpace(const TriangleMesh& mesh, const fusion::FreeSpaceGrid& grid) {
  if (mesh.vertices.empty()) return 0;
  const size_t step = std::max<size_t>(1, mesh.vertices.size() / 10000);
  int64_t sampled = 0, in_free = 0;
  for (size_t i = 0; i < mesh.vertices.size(); i += step, ++sampled) {
    if (grid.IsFreeAt(mesh.vertices[i].cast<double>())) ++in_free;
  }
  return static_cast<double>(in_free) / static_cast<double>(sampled);
}

// What the free-space check did: the grid it used, or why there was none.
json FreeSpaceJson(const Inputs& in, const MapGazeParameters& parameters, const json& counts) {
  if (!in.free_space) {
    return {{"source", nullptr},
            {"note", parameters.check_unobserved
                         ? "no free space given (fuse-mesh's free_space.bin): every mesh hit is taken as it is, "
                           "holes included"
                         : "check_unobserved is false: every mesh hit is taken as it is, holes included"}};
  }
  const int64_t unobserved = counts["unobserved"].get<int64_t>(), hits = counts["hit"].get<int64_t>();
  return {{"source", in.free_space_input->description},
          {"cell_size_m", in.free_space->cell_size_m()},
          {"free_cells", in.free_space->free_cells()},
          {"mesh_vertices_in_free_cells", MeshShareInFreeSpace(in.mesh, *in.free_space)},
          {"unobserved_samples", unobserved},
          {"unobserved_share_of_points", unobserved + hits > 0 ? static_cast<double>(unobserved) / (unobserved + hits) : 0.0}};
}

// A share of `unobserved` samples above this, or of the mesh's vertices in free cells below
// that, suggests a free space of another scan or frame (on the simulated shops: 0-2 % and
// 38-69 %).
constexpr double kSuspectUnobservedShare = 0.3;
constexpr double kSuspectMeshInFreeShare = 0.1;

std::vector<std::string> Warnings(const json& counts, const json& free_space, size_t samples, size_t poses) {
  std::vector<std::string> warnings;
  if (poses == 0) {
    warnings.push_back(
        "the trajectory has no poses, so no gaze sample was mapped: did localize-recording localize any frame?");
  } else if (samples > 0 && counts["hit"].get<int64_t>() + counts["unobserved"].get<int64_t>() == 0) {
    warnings.push_back(
        "no gaze sample hit the mesh: are the mesh and the trajectory in the same frame (the same model)?");
  }
  if (free_space.contains("unobserved_share_of_points") &&
      free_space["unobserved_share_of_points"].get<double>() > kSuspectUnobservedShare) {
    warnings.push_back(absl::StrFormat(
        "%.0f %% of the mapped samples reached the mesh through space the scan never observed: is the free space "
        "from the scan and poses this mesh was fused with?",
        100 * free_space["unobserved_share_of_points"].get<double>()));
  }
  if (free_space.contains("mesh_vertices_in_free_cells") &&
      free_space["mesh_vertices_in_free_cells"].get<double>() < kSuspectMeshInFreeShare) {
    warnings.push_back(absl::StrFormat(
        "the free space barely meets the mesh (%.1f %% of its vertices in free cells, 38-69 %% when they belong "
        "together): is it from the scan and poses this mesh was fused with?",
        100 * free_space["mesh_vertices_in_free_cells"].get<double>()));
  }
  return warnings;
}

}  // namespace

absl::StatusOr<MapGazeParameters> MapGazeParametersFrom(const json& p) {
  A3D_RETURN_IF_ERROR(CheckParameterKeys(
      p, {"mesh", "trajectory", "format", "max_pose_gap_ms", "max_distance_m", "fixation_filter",
          "ivt_velocity_threshold_deg_s", "ivt_velocity_window_ms", "ivt_max_gap_fill_ms", "ivt_merge_adjacent",
          "ivt_merge_max_gap_ms", "ivt_merge_max_angle_deg", "ivt_min_duration_ms", "idt_max_dispersion_deg",
          "idt_min_duration_ms", "idt_max_duration_ms", "saliency_sigma_m", "saliency_radius_sigmas", "scan_id",
          "free_space", "check_unobserved", "unobserved_min_hole_m", "unobserved_skin_m",
          "unobserved_max_edge_distance_m"}));
  MapGazeParameters out;
  A3D_ASSIGN_OR_RETURN(out.mesh, StringParameter(p, "mesh", ""));
  A3D_ASSIGN_OR_RETURN(out.trajectory, StringParameter(p, "trajectory", ""));
  A3D_ASSIGN_OR_RETURN(out.free_space, StringParameter(p, "free_space", ""));
  A3D_ASSIGN_OR_RETURN(out.check_unobserved, BoolParameter(p, "check_unobserved", out.check_unobserved));
  A3D_ASSIGN_OR_RETURN(out.mapping.unobserved.min_hole_m,
                       DoubleParameterIn(p, "unobserved_min_hole_m", out.mapping.unobserved.min_hole_m, 0.01, 10));
  A3D_ASSIGN_OR_RETURN(out.mapping.unobserved.skin_m,
                       DoubleParameterIn(p, "unobserved_skin_m", out.mapping.unobserved.skin_m, 0, 10));
  A3D_ASSIGN_OR_RETURN(out.mapping.unobserved.max_edge_distance_m,
                       DoubleParameterIn(p, "unobserved_max_edge_distance_m",
                                         out.mapping.unobserved.max_edge_distance_m, 0.001, 10));
  A3D_ASSIGN_OR_RETURN(out.format, StringParameter(p, "format", out.format));
  A3D_ASSIGN_OR_RETURN(const double max_gap_ms,
                       DoubleParameterIn(p, "max_pose_gap_ms", 1e-6 * out.mapping.max_pose_gap_ns, 0, 10000));
  out.mapping.max_pose_gap_ns = static_cast<int64_t>(max_gap_ms * 1e6);
  A3D_ASSIGN_OR_RETURN(out.mapping.max_distance_m,
                       DoubleParameterIn(p, "max_distance_m", out.mapping.max_distance_m, 0.01, 1000));
  A3D_ASSIGN_OR_RETURN(out.fixation_filter, StringParameter(p, "fixation_filter", out.fixation_filter));
  if (out.fixation_filter != "ivt" && out.fixation_filter != "idt") {
    return absl::InvalidArgumentError(
        absl::StrCat("parameter 'fixation_filter' must be ivt or idt, got '", out.fixation_filter, "'"));
  }
  A3D_RETURN_IF_ERROR(ReadIvtParameters(p, &out.ivt));
  A3D_RETURN_IF_ERROR(ReadIdtParameters(p, &out.idt));
  A3D_ASSIGN_OR_RETURN(out.saliency.sigma_m, DoubleParameterIn(p, "saliency_sigma_m", out.saliency.sigma_m, 0.001, 10));
  A3D_ASSIGN_OR_RETURN(out.saliency.radius_sigmas,
                       DoubleParameterIn(p, "saliency_radius_sigmas", out.saliency.radius_sigmas, 0.5, 10));
  // scan_id chooses the mesh on the server (server/README.md); the stage only checks it.
  A3D_ASSIGN_OR_RETURN(const int64_t scan_id, IntParameter(p, "scan_id", 0));
  if (scan_id < 0) return absl::InvalidArgumentError("parameter 'scan_id' must be a scan id (> 0)");
  return out;
}

absl::StatusOr<StageResult> RunMapGaze(const StageContext& context) {
  A3D_ASSIGN_OR_RETURN(const MapGazeParameters parameters, MapGazeParametersFrom(context.parameters));
  if (!context.subject_kind.empty() && context.subject_kind != "recording") {
    return absl::InvalidArgumentError(absl::StrCat("map-gaze works on a recording, not a ", context.subject_kind));
  }
  const auto start = StageClock::now();
  context.progress.Report(0.0, "reading the recording, mesh and trajectory");
  A3D_ASSIGN_OR_RETURN(const Inputs in, ReadInputs(context, parameters));
  const double read_s = SecondsSince(start);

  const auto map_start = StageClock::now();
  A3D_ASSIGN_OR_RETURN(const std::vector<gaze::GazeHit> hits, MapInChunks(context, in, parameters.mapping));
  const double map_s = SecondsSince(map_start);

  A3D_RETURN_IF_ERROR(context.progress.CheckCancelled("map-gaze"));
  context.progress.Report(0.7, "detecting fixations");
  const auto fixation_start = StageClock::now();
  const std::vector<gaze::DirectionSample> directions = Directions(hits);
  const std::vector<gaze::Fixation> fixations = parameters.fixation_filter == "ivt"
                                                    ? gaze::DetectFixationsIvt(directions, parameters.ivt)
                                                    : gaze::DetectFixationsIdt(directions, parameters.idt);
  std::vector<FixationRow> rows;
  std::vector<gaze::WeightedPoint> saliency_points;
  double fixation_time_s = 0;
  for (const gaze::Fixation& fixation : fixations) {
    rows.push_back(MakeFixationRow(fixation, hits, in, parameters.mapping));
    fixation_time_s += 1e-3 * fixation.duration_ms();
    if (rows.back().point_world) saliency_points.push_back({*rows.back().point_world, 1e-3 * fixation.duration_ms()});
  }
  const double fixation_s = SecondsSince(fixation_start);

  A3D_RETURN_IF_ERROR(context.progress.CheckCancelled("map-gaze"));
  context.progress.Report(0.8, "accumulating the saliency map");
  const auto saliency_start = StageClock::now();
  A3D_ASSIGN_OR_RETURN(const std::vector<double> saliency,
                       gaze::AccumulateSaliency(in.mesh, saliency_points, parameters.saliency));
  TriangleMesh heat_map = in.mesh;
  heat_map.vertex_colors = gaze::HeatMapColours(saliency);
  const double saliency_s = SecondsSince(saliency_start);

  context.progress.Report(0.9, "writing the results");
  A3D_RETURN_IF_ERROR(
      WriteGazeHitsTable(in.recording.gaze, hits, in.mesh.face_roi, context.output_dir / "gaze_hits.csv"));
  A3D_RETURN_IF_ERROR(WriteFixationsTable(rows, context.output_dir / "fixations.csv"));
  A3D_RETURN_IF_ERROR(WritePly(heat_map, context.output_dir / "saliency.ply"));
  A3D_RETURN_IF_ERROR(WriteSaliencyValues(saliency, context.output_dir / "saliency_values.csv"));

  const json counts = StatusCounts(hits);
  const json free_space = FreeSpaceJson(in, parameters, counts);
  const int64_t hit_count = counts["hit"].get<int64_t>();
  const int64_t valid = static_cast<int64_t>(hits.size()) - counts["invalid_sample"].get<int64_t>();
  const double saliency_max = saliency.empty() ? 0.0 : *std::max_element(saliency.begin(), saliency.end());
  json report = {
      {"samples", hits.size()},
      {"status_counts", counts},
      {"hit_rate", hits.empty() ? 0.0 : static_cast<double>(hit_count) / hits.size()},
      {"hit_rate_of_valid_samples", valid > 0 ? static_cast<double>(hit_count) / valid : 0.0},
      {"fixation_filter", parameters.fixation_filter},
      {"fixations", rows.size()},
      {"fixations_with_point", saliency_points.size()},
      {"fixation_time_s", fixation_time_s},
      {"saliency_sigma_m", parameters.saliency.sigma_m},
      {"saliency_max", saliency_max},
      {"saliency_vertices", std::count_if(saliency.begin(), saliency.end(), [](double v) { return v != 0; })},
      {"mesh",
       {{"source", in.mesh_input.description}, {"vertices", in.mesh.vertices.size()}, {"faces", in.mesh.faces.size()}}},
      {"trajectory", {{"source", in.trajectory_input.description}, {"poses", in.trajectory.size()}}},
      {"free_space", free_space},
      {"warnings", Warnings(counts, free_space, hits.size(), in.trajectory.size())},
      {"timings_s",
       {{"read", read_s},
        {"map", map_s},
        {"fixations", fixation_s},
        {"saliency", saliency_s},
        {"total", SecondsSince(start)}}}};
  A3D_RETURN_IF_ERROR(WriteFileAtomically(context.output_dir / "report.json", report.dump(2) + "\n"));

  StageResult result;
  result.summary = report;
  result.outputs = {{"gaze_hits", "gaze_hits.csv"},
                    {"fixations", "fixations.csv"},
                    {"saliency", "saliency.ply"},
                    {"saliency_values", "saliency_values.csv"},
                    {"summary", "report.json"}};
  result.headline = absl::StrFormat(
      "%d of %d gaze samples hit the mesh (%.1f %%), %d fixations (%s, %.1f s)%s", hit_count, hits.size(),
      100.0 * report["hit_rate"].get<double>(), rows.size(), parameters.fixation_filter, fixation_time_s,
      report["warnings"].empty() ? "" : "; warning: " + report["warnings"][0].get<std::string>());
  return result;
}

}  // namespace a3d::workers

#include "workers/project_rois_stage.h"

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <map>
#include <optional>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/eval/result_tables.h"
#include "core/gaze/gaze_mapping.h"
#include "core/mesh/ply_io.h"
#include "core/scan/scan_reader.h"
#include "core/scan/tum_format.h"
#include "core/util/file_io.h"
#include "core/util/status.h"
#include "workers/roi_files.h"
#include "workers/scan_frames.h"

namespace a3d::workers {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {


// A polygon row's timestamp_ns may differ from its frame's in the list by the rounding of
// the lists' decimal seconds, not more.
constexpr int64_t kFrameTimeToleranceNs = 1'000'000;
constexpr int kViewsPerProgressReport = 10;
constexpr size_t kListedFramesWithoutPose = 10;

struct Inputs {
  StageInput mesh_input;
  TriangleMesh mesh;
  std::optional<StageInput> polygons_input, trajectory_input, rois3d_input, definitions_input;
  std::vector<RoiPolygon> polygons;
  std::vector<TimedPose> trajectory;
  std::vector<roi::ManualRoi3d> manual;
  std::map<int, std::string> names;
  std::optional<FrameSource> source;
};

struct Views {
  std::vector<roi::RoiView> views;
  int frames = 0;  // frames with at least one polygon
  int frames_without_pose = 0;
  std::vector<int64_t> first_frames_without_pose;
  int polygons_used = 0;
};

absl::Status ReadOptionalInputs(const StageContext& context, const ProjectRoisParameters& parameters, Inputs* in) {
  in->polygons_input = FindStageInput(context, "polygons", parameters.polygons);
  in->rois3d_input = FindStageInput(context, "rois3d", parameters.rois3d);
  in->definitions_input = FindStageInput(context, "definitions", parameters.definitions);
  // The server passes the study's definitions as a folder (the JSON with its images).
  if (in->definitions_input && std::filesystem::is_directory(in->definitions_input->path))
    in->definitions_input->path /= "roi_definitions.json";
  if (!in->polygons_input && !in->rois3d_input) {
    return absl::FailedPreconditionError(
        "project-rois needs ROI polygons or manual 3D ROIs: run detect-rois first (the server then passes its "
        "detections) or give --param polygons=FILE.csv and/or --param rois3d=FILE.json");
  }
  if (in->polygons_input) {
    A3D_ASSIGN_OR_RETURN(in->polygons, ReadRoiPolygonsCsv(in->polygons_input->path));
    in->trajectory_input = FindStageInput(context, "trajectory", parameters.trajectory);
    if (!in->trajectory_input) {
      return absl::FailedPreconditionError(
          "project-rois needs the scan camera's poses in the mesh's frame: run build-model first (the server then "
          "passes its trajectory) or give --param trajectory=FILE (TUM)");
    }
    A3D_ASSIGN_OR_RETURN(in->trajectory, ReadTumTrajectory(in->trajectory_input->path));
    A3D_ASSIGN_OR_RETURN(in->source, ReadFrameSource(context.input_dir, parameters.source, "project-rois"));
  }
  if (in->rois3d_input) {
    A3D_ASSIGN_OR_RETURN(in->manual, ReadRois3dJson(in->rois3d_input->path));
  }
  if (in->definitions_input) {
    A3D_ASSIGN_OR_RETURN(in->names, ReadRoiNames(in->definitions_input->path));
  }
  return absl::OkStatus();
}

// With definitions, every ROI id the polygons and manual ROIs use must be defined.
absl::Status CheckRoiIdsDefined(const Inputs& in) {
  if (!in.definitions_input) return absl::OkStatus();
  for (size_t i = 0; i < in.polygons.size(); ++i) {
    if (!in.names.count(in.polygons[i].roi_id)) {
      return absl::InvalidArgumentError(absl::StrCat(
          in.polygons_input->description, ": row ", i + 1, " after the header (frame ", in.polygons[i].frame_index,
          "): roi_id ", in.polygons[i].roi_id, " is not in ", in.definitions_input->description));
    }
  }
  for (const roi::ManualRoi3d& manual : in.manual) {
    if (!in.names.count(manual.roi_id)) {
      return absl::InvalidArgumentError(
          absl::StrCat(manual.name, ": roi_id ", manual.roi_id, " is not in ", in.definitions_input->description));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<Inputs> ReadInputs(const StageContext& context, const ProjectRoisParameters& parameters) {
  Inputs in;
  std::optional<StageInput> mesh = FindStageInput(context, "mesh", parameters.mesh);
  if (!mesh) {
    return absl::FailedPreconditionError(
        "project-rois needs the mesh: run fuse-mesh first (the server then passes its mesh) or give --param "
        "mesh=FILE.ply");
  }
  in.mesh_input = *std::move(mesh);
  A3D_ASSIGN_OR_RETURN(in.mesh, ReadPly(in.mesh_input.path));
  if (in.mesh.faces.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(in.mesh_input.description, ": the mesh has no faces"));
  }
  A3D_RETURN_IF_ERROR(ReadOptionalInputs(context, parameters, &in));
  A3D_RETURN_IF_ERROR(CheckRoiIdsDefined(in));
  return in;
}

// One view per frame with polygons: the frame's pose (interpolated at its time, composed with
// rgb_from_hd) and its polygons. Frames without a pose are counted and skipped.
absl::StatusOr<Views> BuildViews(const Inputs& in, int64_t max_pose_gap_ns) {
  Views out;
  if (!in.source) return out;
  const FrameSource& source = *in.source;
  std::map<int64_t, std::vector<roi::ViewPolygon>> by_frame;
  for (size_t i = 0; i < in.polygons.size(); ++i) {
    const RoiPolygon& row = in.polygons[i];
    if (row.frame_index < 0 || row.frame_index >= static_cast<int64_t>(source.frames.size())) {
      return absl::InvalidArgumentError(
          absl::StrCat(in.polygons_input->description, ": row ", i + 1, " after the header", ": frame_index ",
                       row.frame_index, " is not a row of ", source.list, " (", source.frames.size(), " frames)"));
    }
    const int64_t frame_ns = source.frames[row.frame_index].timestamp_ns;
    if (std::llabs(row.timestamp_ns - frame_ns) > kFrameTimeToleranceNs) {
      return absl::InvalidArgumentError(
          absl::StrCat(in.polygons_input->description, ": row ", i + 1, " after the header: timestamp_ns ",
                       row.timestamp_ns, " is not frame ", row.frame_index, "'s time in ", source.list, " (", frame_ns,
                       "): were the polygons found on this scan's ", source.name, " frames?"));
    }
    by_frame[row.frame_index].push_back({row.roi_id, row.polygon_px});
  }
  out.frames = static_cast<int>(by_frame.size());
  for (auto& [frame, polygons] : by_frame) {
    const std::optional<Rigid3d> world_from_frame = WorldFromFrame(source, in.trajectory, frame, max_pose_gap_ns);
    if (!world_from_frame) {
      ++out.frames_without_pose;
      if (out.first_frames_without_pose.size() < kListedFramesWithoutPose)
        out.first_frames_without_pose.push_back(frame);
      continue;
    }
    out.polygons_used += static_cast<int>(polygons.size());
    out.views.push_back({absl::StrCat(in.polygons_input->description, " frame_index ", frame, " (", source.list, ")"),
                         source.camera, *world_from_frame, std::move(polygons)});
  }
  return out;
}

absl::StatusOr<roi::RoiProjectionResult> Project(const StageContext& context, const Inputs& in, const Views& views,
                                                 const roi::RoiProjectionOptions& options) {
  A3D_ASSIGN_OR_RETURN(std::unique_ptr<roi::RoiProjector> projector, roi::RoiProjector::Create(in.mesh, options));
  for (size_t i = 0; i < views.views.size(); ++i) {
    if (i % kViewsPerProgressReport == 0) {
      A3D_RETURN_IF_ERROR(context.progress.CheckCancelled("project-rois"));
      context.progress.Report(0.1 + 0.75 * static_cast<double>(i) / views.views.size(),
                              absl::StrFormat("voting with view %d of %d", i + 1, views.views.size()));
    }
    A3D_RETURN_IF_ERROR(projector->AddView(views.views[i]));
  }
  A3D_RETURN_IF_ERROR(context.progress.CheckCancelled("project-rois"));
  context.progress.Report(0.85, "labelling the faces");
  return projector->Finish(in.manual);
}

json RoiReport(const roi::RoiProjectionResult& result, const std::map<int, std::string>& names) {
  std::map<int, const roi::Roi3d*> labelled;
  for (const roi::Roi3d& roi : result.rois) labelled[roi.roi_id] = &roi;
  std::map<int, roi::RoiVoteStats> per_roi = result.stats.per_roi;
  for (const auto& [id, name] : names) per_roi[id];  // defined ROIs that nothing mentioned
  json rois = json::array();
  for (const auto& [id, s] : per_roi) {
    const roi::Roi3d* roi = labelled.count(id) ? labelled[id] : nullptr;
    rois.push_back({{"id", id},
                    {"name", RoiName(names, id)},
                    {"views", s.views},
                    {"polygons", s.polygons},
                    {"faces_in_voted", s.faces_in_voted},
                    {"faces_out_voted", s.faces_out_voted},
                    {"in_votes", s.in_votes},
                    {"out_votes", s.out_votes},
                    {"faces_accepted", s.faces_accepted},
                    {"faces_lost_to_other_rois", s.faces_lost_to_other_rois},
                    {"faces_in_dropped_components", s.faces_in_dropped_components},
                    {"faces_automatic", s.faces_automatic},
                    {"faces_manual", s.faces_manual},
                    {"faces", roi ? roi->faces : 0},
                    {"area_m2", roi ? roi->area_m2 : 0.0},
                    {"components", roi ? roi->components.size() : 0}});
  }
  return rois;
}

std::vector<std::string> Warnings(const Inputs& in, const Views& views, const json& rois) {
  std::vector<std::string> warnings;
  if (in.source && views.frames > 0 && views.views.empty()) {
    warnings.push_back(absl::StrCat("no frame with polygons has a pose (", views.frames_without_pose,
                                    " frames): does the trajectory cover the scan's ", in.source->name, " frames?"));
  }
  for (const json& roi : rois) {
    if (roi["faces"].get<int64_t>() > 0) continue;
    const int views_of_roi = roi["views"].get<int>();
    warnings.push_back(absl::StrCat(
        "ROI ", roi["id"].get<int>(), " (", roi["name"].get<std::string>(), ") has no face: ",
        views_of_roi == 0 ? "no view had a polygon of it"
                          : absl::StrCat("polygons in ", views_of_roi, " views, ", roi["faces_in_voted"].get<int64_t>(),
                                         " faces voted in, none reached min_in_votes and vote_threshold")));
  }
  return warnings;
}

json OptionsJson(const ProjectRoisParameters& p) {
  const roi::RoiProjectionOptions& o = p.projection;
  return {{"min_in_votes", o.min_in_votes},
          {"vote_threshold", o.vote_threshold},
          {"margin_fraction", o.margin_fraction},
          {"occlusion_tolerance_m", o.occlusion_tolerance_m},
          {"max_view_angle_deg", o.max_view_angle_deg},
          {"max_distance_m", o.max_distance_m},
          {"min_component_faces", o.min_component_faces},
          {"min_component_area_m2", o.min_component_area_m2},
          {"max_pose_gap_ms", 1e-6 * p.max_pose_gap_ns},
          {"threads", o.threads}};
}

json Source(const std::optional<StageInput>& input) { return input ? json(input->description) : json(nullptr); }

absl::Status WriteLabels(const TriangleMesh& mesh, const std::vector<int>& face_roi, const fs::path& dir) {
  std::vector<FaceRoiLabel> labels;
  for (int face = 0; face < static_cast<int>(face_roi.size()); ++face) {
    if (face_roi[face] >= 0) labels.push_back({face, face_roi[face]});
  }
  A3D_RETURN_IF_ERROR(WriteFaceRoiCsv(labels, dir / "roi_faces.csv"));
  TriangleMesh labelled = mesh;
  labelled.face_roi = face_roi;
  return WritePly(labelled, dir / "mesh_rois.ply");
}

}  // namespace

absl::StatusOr<ProjectRoisParameters> ProjectRoisParametersFrom(const json& p) {
  A3D_RETURN_IF_ERROR(CheckParameterKeys(
      p, {"mesh", "trajectory", "polygons", "rois3d", "definitions", "source", "max_pose_gap_ms", "min_in_votes",
          "vote_threshold", "margin_fraction", "occlusion_tolerance_m", "max_view_angle_deg", "max_distance_m",
          "min_component_faces", "min_component_area_m2", "threads", "polygon_source", "scan_id"}));
  ProjectRoisParameters out;
  for (auto [key, field] : {std::pair{"mesh", &out.mesh}, std::pair{"trajectory", &out.trajectory},
                            std::pair{"polygons", &out.polygons}, std::pair{"rois3d", &out.rois3d},
                            std::pair{"definitions", &out.definitions}, std::pair{"source", &out.source}}) {
    A3D_ASSIGN_OR_RETURN(*field, StringParameter(p, key, *field));
  }
  if (out.source != "auto" && out.source != "hd_rgb" && out.source != "rgb") {
    return absl::InvalidArgumentError(
        absl::StrCat("parameter 'source' must be auto, hd_rgb or rgb, got '", out.source, "'"));
  }
  A3D_ASSIGN_OR_RETURN(const double max_gap_ms,
                       DoubleParameterIn(p, "max_pose_gap_ms", 1e-6 * out.max_pose_gap_ns, 0, 10000));
  out.max_pose_gap_ns = static_cast<int64_t>(max_gap_ms * 1e6);
  roi::RoiProjectionOptions& o = out.projection;
  A3D_ASSIGN_OR_RETURN(o.min_in_votes, IntParameterIn(p, "min_in_votes", o.min_in_votes, 1, 100000));
  A3D_ASSIGN_OR_RETURN(o.vote_threshold, DoubleParameterIn(p, "vote_threshold", o.vote_threshold, 0, 1));
  A3D_ASSIGN_OR_RETURN(o.margin_fraction, DoubleParameterIn(p, "margin_fraction", o.margin_fraction, 0, 10));
  A3D_ASSIGN_OR_RETURN(o.occlusion_tolerance_m,
                       DoubleParameterIn(p, "occlusion_tolerance_m", o.occlusion_tolerance_m, 0, 10));
  A3D_ASSIGN_OR_RETURN(o.max_view_angle_deg, DoubleParameterIn(p, "max_view_angle_deg", o.max_view_angle_deg, 0, 90));
  A3D_ASSIGN_OR_RETURN(o.max_distance_m, DoubleParameterIn(p, "max_distance_m", o.max_distance_m, 0, 1e6));
  A3D_ASSIGN_OR_RETURN(o.min_component_faces,
                       IntParameterIn(p, "min_component_faces", o.min_component_faces, 0, 1 << 30));
  A3D_ASSIGN_OR_RETURN(o.min_component_area_m2,
                       DoubleParameterIn(p, "min_component_area_m2", o.min_component_area_m2, 0, 1e6));
  A3D_ASSIGN_OR_RETURN(o.threads, IntParameterIn(p, "threads", 2, 1, 64));
  A3D_RETURN_IF_ERROR(o.Validate());
  return out;
}

absl::StatusOr<StageResult> RunProjectRois(const StageContext& context) {
  A3D_ASSIGN_OR_RETURN(const ProjectRoisParameters parameters, ProjectRoisParametersFrom(context.parameters));
  if (!context.subject_kind.empty() && context.subject_kind != "scan") {
    return absl::InvalidArgumentError(absl::StrCat("project-rois works on a scan, not a ", context.subject_kind));
  }
  const auto start = StageClock::now();
  context.progress.Report(0.0, "reading the mesh, polygons, trajectory and scan");
  A3D_ASSIGN_OR_RETURN(const Inputs in, ReadInputs(context, parameters));
  A3D_ASSIGN_OR_RETURN(const Views views, BuildViews(in, parameters.max_pose_gap_ns));
  const double read_s = SecondsSince(start);

  const auto vote_start = StageClock::now();
  A3D_ASSIGN_OR_RETURN(const roi::RoiProjectionResult result, Project(context, in, views, parameters.projection));
  const double vote_s = SecondsSince(vote_start);

  context.progress.Report(0.9, "writing the results");
  const auto write_start = StageClock::now();
  A3D_RETURN_IF_ERROR(WriteLabels(in.mesh, result.face_roi, context.output_dir));
  A3D_RETURN_IF_ERROR(
      WriteFileAtomically(context.output_dir / "rois.json", RoisJson(result.rois, in.names).dump(2) + "\n"));
  const int64_t labelled = std::count_if(result.face_roi.begin(), result.face_roi.end(), [](int r) { return r >= 0; });
  const json rois = RoiReport(result, in.names);
  const roi::RoiProjectionStats& stats = result.stats;
  json report = {
      {"source", in.source ? json(in.source->name) : json(nullptr)},
      {"polygons", in.polygons.size()},
      {"polygons_used", views.polygons_used},
      {"frames_with_polygons", views.frames},
      {"views", views.views.size()},
      {"frames_without_pose", views.frames_without_pose},
      {"first_frames_without_pose", views.first_frames_without_pose},
      {"manual_rois", in.manual.size()},
      {"faces_in_view", stats.faces_in_view},
      {"faces_too_oblique", stats.faces_too_oblique},
      {"rays_cast", stats.rays_cast},
      {"faces_visible", stats.faces_visible},
      {"faces_voted", stats.faces_voted},
      {"faces_labelled", labelled},
      {"rois", rois},
      {"options", OptionsJson(parameters)},
      {"mesh",
       {{"source", in.mesh_input.description}, {"vertices", in.mesh.vertices.size()}, {"faces", in.mesh.faces.size()}}},
      {"trajectory", {{"source", Source(in.trajectory_input)}, {"poses", in.trajectory.size()}}},
      {"inputs",
       {{"polygons", Source(in.polygons_input)},
        {"rois3d", Source(in.rois3d_input)},
        {"definitions", Source(in.definitions_input)}}},
      {"warnings", Warnings(in, views, rois)},
  };
  report["timings_s"] = {
      {"read", read_s}, {"vote", vote_s}, {"write", SecondsSince(write_start)}, {"total", SecondsSince(start)}};
  A3D_RETURN_IF_ERROR(WriteFileAtomically(context.output_dir / "report.json", report.dump(2) + "\n"));

  StageResult out;
  out.summary = report;
  out.outputs = {{"roi_faces", "roi_faces.csv"},
                 {"rois", "rois.json"},
                 {"mesh_rois", "mesh_rois.ply"},
                 {"summary", "report.json"}};
  out.headline =
      absl::StrFormat("%d faces in %d ROIs from %d polygons in %d views (%d frames without a pose)%s", labelled,
                      result.rois.size(), views.polygons_used, views.views.size(), views.frames_without_pose,
                      report["warnings"].empty() ? "" : "; warning: " + report["warnings"][0].get<std::string>());
  return out;
}

}  // namespace a3d::workers

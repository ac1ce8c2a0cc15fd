// Inputs a job takes from what other jobs made (server/README.md, "Job inputs"): the model
// a localize-recording job localizes in, the mesh and trajectory map-gaze casts gaze with,
// the poses fuse-mesh fuses with. They are resolved when the job is submitted (so `a3d job
// show` lists what is already known) and again when it is leased, when its dependencies
// have succeeded: a client may submit build-model, fuse-mesh, localize-recording and
// map-gaze at once, each --after the one before. Where an input comes from, first found
// wins: a succeeded dependency that made it, the scan named by parameter scan_id, then the
// newest of the study (or of the subject).
#include <algorithm>
#include <cmath>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "core/util/status.h"
#include "server/service/service_impl.h"

namespace a3d::server {

namespace {

bool SameSubject(const pb::JobSubject& a, const pb::JobSubject& b) {
  if (a.subject_case() != b.subject_case()) return false;
  switch (a.subject_case()) {
    case pb::JobSubject::kScanId:
      return a.scan_id().value() == b.scan_id().value();
    case pb::JobSubject::kRecordingId:
      return a.recording_id().value() == b.recording_id().value();
    case pb::JobSubject::kStudyId:
      return a.study_id().value() == b.study_id().value();
    default:
      return false;
  }
}

std::optional<pb::BlobRef> FileOf(const google::protobuf::Map<std::string, pb::BlobRef>& files,
                                  const std::string& name) {
  const auto it = files.find(name);
  if (it == files.end()) return std::nullopt;
  return it->second;
}

}  // namespace

absl::StatusOr<int64_t> ServiceImpl::ScanIdParameter(const pb::Job& job) {
  const auto& fields = job.parameters().fields();
  const auto it = fields.find("scan_id");
  if (it == fields.end()) return int64_t{0};
  const google::protobuf::Value& value = it->second;
  int64_t scan_id = 0;
  if (value.kind_case() == google::protobuf::Value::kNumberValue) {
    const double number = value.number_value();  // a Struct carries every number as a double
    if (number == std::floor(number) && number > 0 && number < 9e15) scan_id = static_cast<int64_t>(number);
  } else if (value.kind_case() == google::protobuf::Value::kStringValue) {
    if (!absl::SimpleAtoi(value.string_value(), &scan_id)) scan_id = 0;
  }
  if (scan_id <= 0) return absl::InvalidArgumentError("parameter 'scan_id' must be a scan id (a positive integer)");
  absl::StatusOr<pb::Scan> scan = LoadScan(scan_id);
  if (!scan.ok() || scan->study_id().value() != job.study_id().value()) {
    return absl::InvalidArgumentError(
        absl::StrCat("parameter 'scan_id': scan ", scan_id, " is not a scan of study ", job.study_id().value()));
  }
  return scan_id;
}

absl::StatusOr<std::vector<pb::Model>> ServiceImpl::StudyModels(int64_t study_id) {
  A3D_ASSIGN_OR_RETURN(Statement query,
                       db_->Prepare("SELECT id, model_json FROM models WHERE study_id = ? ORDER BY id DESC"));
  query.Bind(1, study_id);
  std::vector<pb::Model> models;
  while (true) {
    A3D_ASSIGN_OR_RETURN(const bool row, query.Step());
    if (!row) break;
    pb::Model model;
    A3D_RETURN_IF_ERROR(FromJson(query.ColumnText(1), &model, "model"));
    model.mutable_id()->set_value(query.ColumnInt64(0));
    models.push_back(std::move(model));
  }
  return models;
}

absl::StatusOr<std::vector<pb::Job>> ServiceImpl::SucceededJobs(int64_t study_id, const std::string& type) {
  A3D_ASSIGN_OR_RETURN(Statement query,
                       db_->Prepare("SELECT id FROM jobs WHERE study_id = ? AND type = ? AND state = ? "
                                    "ORDER BY updated_unix_ns DESC, id DESC"));
  query.Bind(1, study_id).Bind(2, type).Bind(3, static_cast<int64_t>(pb::JOB_STATE_SUCCEEDED));
  std::vector<int64_t> ids;
  while (true) {
    A3D_ASSIGN_OR_RETURN(const bool row, query.Step());
    if (!row) break;
    ids.push_back(query.ColumnInt64(0));
  }
  std::vector<pb::Job> jobs;
  for (const int64_t id : ids) {
    A3D_ASSIGN_OR_RETURN(pb::Job job, LoadJob(id));
    jobs.push_back(std::move(job));
  }
  return jobs;
}

// The job's succeeded dependencies of `type`, newest first.
absl::StatusOr<std::vector<pb::Job>> ServiceImpl::SucceededDependencies(const pb::Job& job, const std::string& type) {
  std::vector<pb::Job> dependencies;
  for (const pb::JobId& id : job.depends_on()) {
    A3D_ASSIGN_OR_RETURN(pb::Job dependency, LoadJob(id.value()));
    if (dependency.type() == type && dependency.state() == pb::JOB_STATE_SUCCEEDED)
      dependencies.push_back(std::move(dependency));
  }
  std::sort(dependencies.begin(), dependencies.end(),
            [](const pb::Job& a, const pb::Job& b) { return a.id().value() > b.id().value(); });
  return dependencies;
}

// The model a localize-recording job localizes in: one a build-model dependency made, else
// the newest of the scan `scan_id` names, else the newest of the study.
absl::StatusOr<std::optional<pb::Model>> ServiceImpl::ModelForJob(const pb::Job& job) {
  A3D_ASSIGN_OR_RETURN(const std::vector<pb::Model> models, StudyModels(job.study_id().value()));
  A3D_ASSIGN_OR_RETURN(const std::vector<pb::Job> builds, SucceededDependencies(job, "build-model"));
  for (const pb::Job& build : builds) {
    for (const pb::Model& model : models) {
      if (model.job_id().value() == build.id().value()) return model;
    }
  }
  A3D_ASSIGN_OR_RETURN(const int64_t scan_id, ScanIdParameter(job));
  for (const pb::Model& model : models) {
    if (scan_id == 0 || model.scan_id().value() == scan_id) return model;
  }
  return std::optional<pb::Model>();
}

// The localized trajectory of the recording: a localize-recording dependency's, else the
// newest succeeded one's. Also the job that made it, for the model it used.
absl::StatusOr<std::optional<pb::Job>> ServiceImpl::LocalizationForJob(const pb::Job& job) {
  A3D_ASSIGN_OR_RETURN(std::vector<pb::Job> candidates, SucceededDependencies(job, "localize-recording"));
  A3D_ASSIGN_OR_RETURN(const std::vector<pb::Job> all, SucceededJobs(job.study_id().value(), "localize-recording"));
  candidates.insert(candidates.end(), all.begin(), all.end());
  for (const pb::Job& candidate : candidates) {
    if (SameSubject(candidate.subject(), job.subject()) && candidate.outputs().count("trajectory")) return candidate;
  }
  return std::optional<pb::Job>();
}

// The mesh map-gaze casts into: a fuse-mesh dependency's; else of the scan named by
// scan_id, else of the scan whose model `localization` localized in (preferring the mesh
// fused with that model's poses, so mesh and trajectory share the model's frame), else the
// newest of the study. `*scan_id` is the scan looked for (0: any).
absl::StatusOr<std::optional<pb::BlobRef>> ServiceImpl::MeshForJob(const pb::Job& job,
                                                                   const std::optional<pb::Job>& localization,
                                                                   int64_t* scan_id) {
  A3D_ASSIGN_OR_RETURN(const std::vector<pb::Job> fusions, SucceededDependencies(job, "fuse-mesh"));
  for (const pb::Job& fusion : fusions) {
    if (auto mesh = FileOf(fusion.outputs(), "mesh")) return mesh;
  }
  A3D_ASSIGN_OR_RETURN(*scan_id, ScanIdParameter(job));
  std::optional<pb::BlobRef> model_trajectory;
  if (localization && localization->inputs().count("model")) {
    A3D_ASSIGN_OR_RETURN(const std::vector<pb::Model> models, StudyModels(job.study_id().value()));
    for (const pb::Model& model : models) {
      const std::optional<pb::BlobRef> folder = FileOf(model.files(), "model");
      if (!folder || folder->sha256() != localization->inputs().at("model").sha256()) continue;
      if (*scan_id == 0) *scan_id = model.scan_id().value();
      if (model.scan_id().value() == *scan_id) model_trajectory = FileOf(model.files(), "trajectory");
      break;
    }
  }
  A3D_ASSIGN_OR_RETURN(const std::vector<pb::Job> all, SucceededJobs(job.study_id().value(), "fuse-mesh"));
  std::optional<pb::BlobRef> newest;
  for (const pb::Job& fusion : all) {
    const std::optional<pb::BlobRef> mesh = FileOf(fusion.outputs(), "mesh");
    if (!mesh || (*scan_id != 0 && fusion.subject().scan_id().value() != *scan_id)) continue;
    const std::optional<pb::BlobRef> poses = FileOf(fusion.inputs(), "trajectory");
    if (model_trajectory && poses && poses->sha256() == model_trajectory->sha256()) return mesh;
    if (!newest) newest = mesh;
  }
  return newest;
}

absl::Status ServiceImpl::ResolveJobInputs(const pb::Job& job, bool required,
                                           std::map<std::string, pb::BlobRef>* inputs) {
  const int64_t study_id = job.study_id().value();
  if (job.type() == "detect-rois" || job.type() == "project-rois") return ResolveRoiJobInputs(job, required, inputs);
  if (job.type() == "fuse-mesh") {
    // Optional: without a model the worker fuses with the scan's own trajectory.
    A3D_ASSIGN_OR_RETURN(const std::vector<pb::Job> builds, SucceededDependencies(job, "build-model"));
    for (const pb::Job& build : builds) {
      if (auto trajectory = FileOf(build.outputs(), "trajectory")) {
        (*inputs)["trajectory"] = *trajectory;
        return absl::OkStatus();
      }
    }
    A3D_ASSIGN_OR_RETURN(std::optional<pb::BlobRef> trajectory,
                         NewestModelFile(job.subject().scan_id().value(), "trajectory"));
    if (trajectory) (*inputs)["trajectory"] = *trajectory;
    return absl::OkStatus();
  }
  if (job.type() == "localize-recording") {
    A3D_ASSIGN_OR_RETURN(const std::optional<pb::Model> model, ModelForJob(job));
    const std::optional<pb::BlobRef> folder = model ? FileOf(model->files(), "model") : std::nullopt;
    if (folder) {
      (*inputs)["model"] = *folder;
    } else if (required) {
      A3D_ASSIGN_OR_RETURN(const int64_t scan_id, ScanIdParameter(job));
      return absl::FailedPreconditionError(
          scan_id != 0 ? absl::StrCat("no model of scan ", scan_id, ": run build-model on it first")
                       : absl::StrCat("no model of study ", study_id, ": run build-model first"));
    }
    return absl::OkStatus();
  }
  if (job.type() == "map-gaze") {
    A3D_ASSIGN_OR_RETURN(const std::optional<pb::Job> localization, LocalizationForJob(job));
    if (localization) {
      (*inputs)["trajectory"] = localization->outputs().at("trajectory");
    } else if (required) {
      return absl::FailedPreconditionError(absl::StrCat("no camera trajectory of recording ",
                                                        job.subject().recording_id().value(),
                                                        ": run localize-recording on it first"));
    }
    int64_t scan_id = 0;
    // The ROI-labelled mesh when project-rois ran for the model, so gaze hits carry ROI ids.
    A3D_ASSIGN_OR_RETURN(std::optional<pb::BlobRef> mesh, LabelledMeshForJob(job, localization));
    if (!mesh) {
      A3D_ASSIGN_OR_RETURN(mesh, MeshForJob(job, localization, &scan_id));
    }
    if (mesh) {
      (*inputs)["mesh"] = *mesh;
      A3D_ASSIGN_OR_RETURN(const std::optional<pb::BlobRef> free_space, FreeSpaceForMesh(study_id, *mesh));
      if (free_space) (*inputs)["free_space"] = *free_space;
    } else if (required) {
      return absl::FailedPreconditionError(
          scan_id != 0 ? absl::StrCat("no mesh of scan ", scan_id, ": run fuse-mesh on it first")
                       : absl::StrCat("no mesh of study ", study_id, ": run fuse-mesh first"));
    }
  }
  return absl::OkStatus();
}

// The scan's free space that goes with a mesh (map-gaze's check of rays through holes): the
// "free_space" of the fuse-mesh job that wrote the mesh, or, for a mesh project-rois
// labelled, of the one that wrote the mesh it labelled. None for meshes fused before
// fuse-mesh wrote free space.
absl::StatusOr<std::optional<pb::BlobRef>> ServiceImpl::FreeSpaceForMesh(int64_t study_id, const pb::BlobRef& mesh) {
  std::string fused_sha256 = mesh.sha256();
  A3D_ASSIGN_OR_RETURN(const std::vector<pb::Job> projections, SucceededJobs(study_id, "project-rois"));
  for (const pb::Job& projection : projections) {
    const std::optional<pb::BlobRef> labelled = FileOf(projection.outputs(), "mesh_rois");
    const std::optional<pb::BlobRef> input = FileOf(projection.inputs(), "mesh");
    if (labelled && input && labelled->sha256() == mesh.sha256()) {
      fused_sha256 = input->sha256();
      break;
    }
  }
  A3D_ASSIGN_OR_RETURN(const std::vector<pb::Job> fusions, SucceededJobs(study_id, "fuse-mesh"));
  for (const pb::Job& fusion : fusions) {
    const std::optional<pb::BlobRef> fused = FileOf(fusion.outputs(), "mesh");
    if (fused && fused->sha256() == fused_sha256) return FileOf(fusion.outputs(), "free_space");
  }
  return std::optional<pb::BlobRef>();
}

// ---------------------------------------------------------------------------- ROIs (issue 8)

namespace {

// Parameter `polygon_source` of project-rois (read by the server; the stage's own `source`
// names the frames the polygons count): where its 2D polygons come from.
absl::StatusOr<bool> ManualPolygonsParameter(const pb::Job& job) {
  const auto& fields = job.parameters().fields();
  const auto it = fields.find("polygon_source");
  if (it == fields.end()) return false;
  if (it->second.kind_case() == google::protobuf::Value::kStringValue) {
    if (it->second.string_value() == "manual") return true;
    if (it->second.string_value() == "auto") return false;
  }
  return absl::InvalidArgumentError("parameter 'polygon_source' must be \"auto\" (detect-rois' detections, the default) or "
                                    "\"manual\" (the scan's uploaded polygons)");
}

}  // namespace

// project-rois' mesh and poses, which must share a frame. The model: a build-model
// dependency's; else the one the mesh was fused with; else the scan's newest. The mesh: a
// fuse-mesh dependency's; else the scan's newest fused with that model's poses; else the
// scan's newest (and then the model it was fused with, unless a dependency named one).
absl::StatusOr<ServiceImpl::ProjectionInputs> ServiceImpl::ProjectionMeshAndPoses(const pb::Job& job) {
  const int64_t study_id = job.study_id().value();
  const int64_t scan_id = job.subject().scan_id().value();
  A3D_ASSIGN_OR_RETURN(const std::vector<pb::Model> models, StudyModels(study_id));
  const auto model_with_poses = [&](const std::optional<pb::BlobRef>& poses) -> std::optional<pb::Model> {
    for (const pb::Model& candidate : models) {
      const std::optional<pb::BlobRef> candidate_poses = FileOf(candidate.files(), "trajectory");
      if (poses && candidate_poses && candidate_poses->sha256() == poses->sha256()) return candidate;
    }
    return std::nullopt;
  };
  std::optional<pb::Model> model;
  A3D_ASSIGN_OR_RETURN(const std::vector<pb::Job> builds, SucceededDependencies(job, "build-model"));
  for (const pb::Job& build : builds) {
    for (const pb::Model& candidate : models) {
      if (!model && candidate.job_id().value() == build.id().value()) model = candidate;
    }
  }
  const bool model_given = model.has_value();
  std::optional<pb::BlobRef> mesh, mesh_poses;
  A3D_ASSIGN_OR_RETURN(const std::vector<pb::Job> fusions, SucceededDependencies(job, "fuse-mesh"));
  for (const pb::Job& fusion : fusions) {
    if (!mesh && FileOf(fusion.outputs(), "mesh")) {
      mesh = FileOf(fusion.outputs(), "mesh");
      mesh_poses = FileOf(fusion.inputs(), "trajectory");
    }
  }
  if (!model) model = model_with_poses(mesh_poses);
  for (const pb::Model& candidate : models) {
    if (!model && candidate.scan_id().value() == scan_id) model = candidate;
  }
  if (!mesh) {
    const std::optional<pb::BlobRef> poses = model ? FileOf(model->files(), "trajectory") : std::nullopt;
    A3D_ASSIGN_OR_RETURN(const std::vector<pb::Job> all, SucceededJobs(study_id, "fuse-mesh"));
    for (const pb::Job& fusion : all) {
      const std::optional<pb::BlobRef> candidate = FileOf(fusion.outputs(), "mesh");
      if (!candidate || fusion.subject().scan_id().value() != scan_id) continue;
      const std::optional<pb::BlobRef> candidate_poses = FileOf(fusion.inputs(), "trajectory");
      if (poses && candidate_poses && candidate_poses->sha256() == poses->sha256()) {
        mesh = candidate;
        mesh_poses = candidate_poses;
        break;
      }
      if (!mesh) {  // the newest, unless one fused with the model's poses comes later
        mesh = candidate;
        mesh_poses = candidate_poses;
      }
    }
    // The newest mesh was fused with another model's poses: that model it is.
    if (!model_given && model_with_poses(mesh_poses)) model = model_with_poses(mesh_poses);
  }
  ProjectionInputs found;
  found.trajectory = model ? FileOf(model->files(), "trajectory") : std::nullopt;
  found.mesh = mesh;
  if (model) {
    A3D_ASSIGN_OR_RETURN(found.rois3d, ModelManualRois(model->id().value()));
  }
  return found;
}

// detect-rois: "definitions", the study's definitions folder, and the model's "trajectory"
// and the scan's "mesh" (ProjectionMeshAndPoses) when both exist. project-rois also takes the
// model's "trajectory" and the scan's "mesh" (required), the model's manual 3D
// ROIs as "rois3d" when it has some, and the 2D "polygons" (a detect-rois dependency's
// detections, else the scan's newest; with polygon_source=manual the scan's uploaded
// polygons), which manual 3D ROIs make optional unless polygon_source=manual.
absl::Status ServiceImpl::ResolveRoiJobInputs(const pb::Job& job, bool required,
                                              std::map<std::string, pb::BlobRef>* inputs) {
  const int64_t study_id = job.study_id().value();
  const int64_t scan_id = job.subject().scan_id().value();
  bool manual = false;
  if (job.type() == "project-rois") {
    A3D_ASSIGN_OR_RETURN(manual, ManualPolygonsParameter(job));
  }
  A3D_ASSIGN_OR_RETURN(const pb::RoiDefinitions definitions, LoadRoiDefinitions(study_id));
  if (definitions.has_folder()) {
    (*inputs)["definitions"] = definitions.folder();
  } else if (required) {
    return absl::FailedPreconditionError(absl::StrCat("no ROI definitions in study ", study_id,
                                                      ": upload them with `a3d roi-definitions upload --study ", study_id,
                                                      " FILE.json`"));
  }
  A3D_ASSIGN_OR_RETURN(const ProjectionInputs projection, ProjectionMeshAndPoses(job));
  if (job.type() == "detect-rois") {
    // Optional: with both, detect-rois carries its detections to every frame (docs/rois.md,
    // "Propagation"); without, it says so in its report.
    if (projection.trajectory && projection.mesh) {
      (*inputs)["trajectory"] = *projection.trajectory;
      (*inputs)["mesh"] = *projection.mesh;
    }
    return absl::OkStatus();
  }
  const std::optional<pb::BlobRef>& trajectory = projection.trajectory;
  const std::optional<pb::BlobRef>& mesh = projection.mesh;
  if (trajectory) {
    (*inputs)["trajectory"] = *trajectory;
  } else if (required) {
    return absl::FailedPreconditionError(absl::StrCat("no model of scan ", scan_id, ": run build-model on it first"));
  }
  if (mesh) {
    (*inputs)["mesh"] = *mesh;
  } else if (required) {
    return absl::FailedPreconditionError(absl::StrCat("no mesh of scan ", scan_id, ": run fuse-mesh on it first"));
  }

  std::optional<pb::BlobRef> polygons;
  if (manual) {
    A3D_ASSIGN_OR_RETURN(const std::optional<pb::ScanRoiPolygons> uploaded, LoadScanRoiPolygons(scan_id));
    if (uploaded) polygons = uploaded->csv();
  } else {
    A3D_ASSIGN_OR_RETURN(std::vector<pb::Job> detections, SucceededDependencies(job, "detect-rois"));
    A3D_ASSIGN_OR_RETURN(const std::vector<pb::Job> all, SucceededJobs(study_id, "detect-rois"));
    detections.insert(detections.end(), all.begin(), all.end());
    for (const pb::Job& detection : detections) {
      if (!polygons && SameSubject(detection.subject(), job.subject())) polygons = FileOf(detection.outputs(), "detections");
    }
  }
  if (projection.rois3d) (*inputs)["rois3d"] = *projection.rois3d;
  if (polygons) {
    (*inputs)["polygons"] = *polygons;
  } else if (required && (manual || !projection.rois3d)) {  // manual 3D ROIs alone are enough
    return absl::FailedPreconditionError(
        manual ? absl::StrCat("no manual ROI polygons of scan ", scan_id, ": upload them with `a3d roi-polygons upload --scan ",
                              scan_id, " FILE.csv` (or submit without polygon_source=manual to use detect-rois' detections)")
               : absl::StrCat("no ROI detections of scan ", scan_id, ": run detect-rois on it first (or upload manual "
                              "polygons with `a3d roi-polygons upload` and submit with polygon_source=manual)"));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::optional<pb::BlobRef>> ServiceImpl::LabelledMeshForJob(const pb::Job& job,
                                                                           const std::optional<pb::Job>& localization) {
  A3D_ASSIGN_OR_RETURN(const std::vector<pb::Model> models, StudyModels(job.study_id().value()));
  std::optional<pb::Model> model;
  if (localization && localization->inputs().count("model")) {
    const std::string& folder = localization->inputs().at("model").sha256();
    for (const pb::Model& candidate : models) {
      const std::optional<pb::BlobRef> files = FileOf(candidate.files(), "model");
      if (!model && files && files->sha256() == folder) model = candidate;
    }
  }
  if (!model) {
    A3D_ASSIGN_OR_RETURN(const int64_t scan_id, ScanIdParameter(job));
    for (const pb::Model& candidate : models) {
      if (!model && (scan_id == 0 || candidate.scan_id().value() == scan_id)) model = candidate;
    }
  }
  const std::optional<pb::BlobRef> model_trajectory = model ? FileOf(model->files(), "trajectory") : std::nullopt;
  // A project-rois dependency's, when it projected with that model's poses (or no model is known).
  A3D_ASSIGN_OR_RETURN(const std::vector<pb::Job> projections, SucceededDependencies(job, "project-rois"));
  for (const pb::Job& projection : projections) {
    const std::optional<pb::BlobRef> mesh = FileOf(projection.outputs(), "mesh_rois");
    const std::optional<pb::BlobRef> poses = FileOf(projection.inputs(), "trajectory");
    if (mesh && (!model_trajectory || (poses && poses->sha256() == model_trajectory->sha256()))) return mesh;
  }
  if (!model) return std::optional<pb::BlobRef>();
  A3D_ASSIGN_OR_RETURN(const pb::ModelRois rois, LoadModelRois(*model));
  return FileOf(rois.files(), "mesh_rois");
}

}  // namespace a3d::server

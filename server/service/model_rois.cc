// The 3D ROIs of a model (issue 8, docs/rois.md): recorded from a succeeded project-rois
// job, or uploaded (roi_faces.csv + rois.json), edited one ROI at a time; and the manual 3D
// ROIs (rois3d.json) a lab drew on the model, which project-rois applies.
#include <map>
#include <set>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/util/logging.h"
#include "core/util/status.h"
#include "server/service/roi_files.h"
#include "server/service/service_impl.h"

namespace a3d::server {

// ---------------------------------------------------------------------------- 3D ROIs of a model

absl::StatusOr<pb::Model> ServiceImpl::LoadModel(int64_t model_id) {
  if (model_id <= 0) return absl::InvalidArgumentError("model id is missing (want an id > 0)");
  A3D_ASSIGN_OR_RETURN(Statement query, db_->Prepare("SELECT model_json FROM models WHERE id = ?"));
  query.Bind(1, model_id);
  A3D_ASSIGN_OR_RETURN(const bool found, query.Step());
  if (!found) return absl::NotFoundError(absl::StrCat("model ", model_id, " does not exist"));
  pb::Model model;
  A3D_RETURN_IF_ERROR(FromJson(query.ColumnText(0), &model, "model"));
  model.mutable_id()->set_value(model_id);
  return model;
}

absl::StatusOr<pb::ModelRois> ServiceImpl::LoadModelRois(const pb::Model& model) {
  pb::ModelRois rois;
  A3D_ASSIGN_OR_RETURN(Statement query, db_->Prepare("SELECT rois_json FROM model_rois WHERE model_id = ?"));
  query.Bind(1, model.id().value());
  A3D_ASSIGN_OR_RETURN(const bool found, query.Step());
  if (found) A3D_RETURN_IF_ERROR(FromJson(query.ColumnText(0), &rois, "model ROIs"));
  *rois.mutable_model_id() = model.id();
  *rois.mutable_study_id() = model.study_id();
  *rois.mutable_scan_id() = model.scan_id();
  rois.clear_manual_rois3d();
  rois.clear_manual_roi_ids();
  A3D_ASSIGN_OR_RETURN(Statement manual,
                       db_->Prepare("SELECT rois3d_sha256, roi_ids_json FROM model_manual_rois WHERE model_id = ?"));
  manual.Bind(1, model.id().value());
  A3D_ASSIGN_OR_RETURN(const bool has_manual, manual.Step());
  if (has_manual) {
    const std::string sha = manual.ColumnText(0);
    const nlohmann::json ids = nlohmann::json::parse(manual.ColumnText(1), nullptr, /*allow_exceptions=*/false);
    A3D_ASSIGN_OR_RETURN(*rois.mutable_manual_rois3d(), LoadBlob(sha));
    if (ids.is_array()) {
      for (const nlohmann::json& id : ids) {
        if (id.is_number_integer()) rois.add_manual_roi_ids()->set_value(id.get<int64_t>());
      }
    }
  }
  return rois;
}

absl::Status ServiceImpl::SaveModelRois(const pb::ModelRois& rois) {
  if (rois.files().empty()) {
    A3D_ASSIGN_OR_RETURN(Statement remove, db_->Prepare("DELETE FROM model_rois WHERE model_id = ?"));
    remove.Bind(1, rois.model_id().value());
    return remove.Run();
  }
  A3D_ASSIGN_OR_RETURN(Statement upsert,
                       db_->Prepare("INSERT OR REPLACE INTO model_rois (model_id, study_id, source, job_id, rois_json, "
                                    "updated_unix_ns) VALUES (?, ?, ?, ?, ?, ?)"));
  upsert.Bind(1, rois.model_id().value()).Bind(2, rois.study_id().value()).Bind(3, static_cast<int64_t>(rois.source()));
  if (rois.job_id().value() > 0) {
    upsert.Bind(4, rois.job_id().value());
  } else {
    upsert.BindNull(4);
  }
  pb::ModelRois stored = rois;  // the manual 3D ROIs have their own table
  stored.clear_manual_rois3d();
  stored.clear_manual_roi_ids();
  upsert.Bind(5, ToJson(stored)).Bind(6, rois.updated_unix_ns());
  return upsert.Run();
}

// A succeeded project-rois job's outputs become the 3D ROIs of the model whose trajectory it
// projected with (mu_ held, in CompleteJob's transaction). A rois.json that does not parse
// is recorded without the per-ROI list (logged): the job did succeed, and its files remain.
absl::Status ServiceImpl::RecordModelRois(const pb::Job& job, const pb::CompleteJobRequest& request) {
  const auto trajectory = job.inputs().find("trajectory");
  if (trajectory == job.inputs().end()) return absl::OkStatus();
  A3D_ASSIGN_OR_RETURN(const std::vector<pb::Model> models, StudyModels(job.study_id().value()));
  const pb::Model* model = nullptr;
  for (const pb::Model& candidate : models) {
    const auto poses = candidate.files().find("trajectory");
    if (poses != candidate.files().end() && poses->second.sha256() == trajectory->second.sha256()) {
      model = &candidate;
      break;
    }
  }
  if (model == nullptr) {
    A3D_LOG_WARN("job {} (project-rois): no model has its input trajectory; its ROIs are not recorded", job.id().value());
    return absl::OkStatus();
  }
  pb::ModelRois rois;
  *rois.mutable_model_id() = model->id();
  *rois.mutable_study_id() = model->study_id();
  *rois.mutable_scan_id() = model->scan_id();
  rois.set_source(pb::ROI_SOURCE_AUTO);
  *rois.mutable_job_id() = job.id();
  rois.set_updated_unix_ns(Now());
  for (const char* name : {"roi_faces", "rois", "mesh_rois", "summary"}) {
    const auto output = request.outputs().find(name);
    if (output != request.outputs().end()) (*rois.mutable_files())[name == std::string("summary") ? "report" : name] = output->second;
  }
  if (const auto json = request.outputs().find("rois"); json != request.outputs().end()) {
    absl::StatusOr<std::string> text = blobs_->ReadAll(json->second.sha256());
    absl::StatusOr<std::vector<pb::ModelRoi>> parsed =
        text.ok() ? ParseModelRoisJson(*text, absl::StrCat("job ", job.id().value(), " output rois.json"))
                  : absl::StatusOr<std::vector<pb::ModelRoi>>(text.status());
    if (parsed.ok()) {
      for (pb::ModelRoi& roi : *parsed) *rois.add_rois() = std::move(roi);
    } else {
      A3D_LOG_WARN("job {} (project-rois): {}", job.id().value(), std::string(parsed.status().message()));
    }
  }
  return SaveModelRois(rois);
}

absl::StatusOr<pb::ModelRois> ServiceImpl::ListModelRois(const Principal& principal, const pb::ListModelRoisRequest& request) {
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(const pb::Model model, LoadModel(request.model_id().value()));
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kReadStudy, model.study_id().value()));
  return LoadModelRois(model);
}

absl::StatusOr<pb::ModelRois> ServiceImpl::ReplaceModelRois(const Principal& principal,
                                                            const pb::ReplaceModelRoisRequest& request) {
  pb::Model model;
  pb::ModelRois rois;
  std::set<int64_t> defined;
  {
    std::lock_guard lock(mu_);
    A3D_ASSIGN_OR_RETURN(model, LoadModel(request.model_id().value()));
    const int64_t study_id = model.study_id().value();
    A3D_RETURN_IF_ERROR(Authorize(principal, Action::kWriteAnalysis, study_id));
    if (request.roi_faces().sha256().empty() || request.rois().sha256().empty()) {
      return absl::InvalidArgumentError("roi_faces (roi_faces.csv) and rois (rois.json) are both required");
    }
    const std::vector<std::pair<const char*, const pb::BlobRef*>> files = {
        {"roi_faces", &request.roi_faces()}, {"rois", &request.rois()}, {"mesh_rois", &request.mesh_rois()}};
    for (const auto& [name, blob] : files) {
      if (blob->sha256().empty()) continue;
      absl::StatusOr<pb::BlobRef> stored = RequireStudyBlob(blob->sha256(), study_id);
      if (!stored.ok()) return Annotate(stored.status(), name);
      (*rois.mutable_files())[name] = *stored;
    }
    A3D_ASSIGN_OR_RETURN(const pb::RoiDefinitions definitions, LoadRoiDefinitions(study_id));
    for (const pb::Roi& roi : definitions.rois()) defined.insert(roi.id().value());
  }
  A3D_ASSIGN_OR_RETURN(const std::string faces_text, blobs_->ReadAll(request.roi_faces().sha256()));
  A3D_ASSIGN_OR_RETURN(const auto faces_per_roi, ParseRoiFacesCsv(faces_text, "roi_faces.csv"));
  A3D_ASSIGN_OR_RETURN(const std::string rois_text, blobs_->ReadAll(request.rois().sha256()));
  A3D_ASSIGN_OR_RETURN(std::vector<pb::ModelRoi> parsed, ParseModelRoisJson(rois_text, "rois.json"));
  std::map<int64_t, int64_t> listed;
  for (const pb::ModelRoi& roi : parsed) listed[roi.id().value()] = roi.faces();
  for (const auto& [roi_id, faces] : faces_per_roi) {
    if (!listed.count(roi_id)) {
      return absl::InvalidArgumentError(absl::StrCat("roi_faces.csv labels ", faces, " faces with ROI ", roi_id,
                                                     ", which rois.json does not list"));
    }
  }
  for (const auto& [roi_id, faces] : listed) {
    const auto labelled = faces_per_roi.find(roi_id);
    const int64_t counted = labelled == faces_per_roi.end() ? 0 : labelled->second;
    if (counted != faces) {
      return absl::InvalidArgumentError(absl::StrCat("rois.json: ROI ", roi_id, " has faces ", faces,
                                                     " but roi_faces.csv labels ", counted));
    }
    if (!defined.empty() && !defined.count(roi_id)) {
      return absl::InvalidArgumentError(absl::StrCat("rois.json: ROI ", roi_id, " is not among the ROI definitions of study ",
                                                     model.study_id().value()));
    }
  }
  if (!request.mesh_rois().sha256().empty()) {
    A3D_ASSIGN_OR_RETURN(std::unique_ptr<BlobStream> stream, blobs_->Open(request.mesh_rois().sha256(), 0));
    A3D_ASSIGN_OR_RETURN(const std::string head, stream->Read(4));
    if (head.rfind("ply", 0) != 0) return absl::InvalidArgumentError("mesh_rois is not a PLY file (it does not start with 'ply')");
  }
  *rois.mutable_model_id() = model.id();
  *rois.mutable_study_id() = model.study_id();
  *rois.mutable_scan_id() = model.scan_id();
  rois.set_source(pb::ROI_SOURCE_MANUAL);
  for (pb::ModelRoi& roi : parsed) *rois.add_rois() = std::move(roi);
  std::lock_guard lock(mu_);
  rois.set_updated_unix_ns(Now());
  A3D_RETURN_IF_ERROR(db_->Transaction([&] { return SaveModelRois(rois); }));
  return LoadModelRois(model);
}

absl::StatusOr<pb::ModelRois> ServiceImpl::DeleteModelRoi(const Principal& principal, const pb::DeleteModelRoiRequest& request) {
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(const pb::Model model, LoadModel(request.model_id().value()));
  const int64_t study_id = model.study_id().value();
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kWriteAnalysis, study_id));
  A3D_ASSIGN_OR_RETURN(pb::ModelRois rois, LoadModelRois(model));
  const int64_t roi_id = request.roi_id().value();
  pb::ModelRois kept = rois;
  kept.clear_rois();
  for (const pb::ModelRoi& roi : rois.rois()) {
    if (roi.id().value() != roi_id) *kept.add_rois() = roi;
  }
  if (kept.rois_size() == rois.rois_size()) {
    return absl::NotFoundError(absl::StrCat("model ", model.id().value(), " has no ROI with id ", roi_id));
  }
  // The files without the ROI; the labelled mesh still carries it and is dropped.
  const auto files = rois.files();
  if (files.count("roi_faces")) {
    A3D_ASSIGN_OR_RETURN(const std::string text, blobs_->ReadAll(files.at("roi_faces").sha256()));
    A3D_ASSIGN_OR_RETURN(const std::string filtered, RemoveRoiFromRoiFacesCsv(text, roi_id));
    A3D_ASSIGN_OR_RETURN((*kept.mutable_files())["roi_faces"], StoreBytesLocked(filtered, study_id, "text/csv"));
  }
  if (files.count("rois")) {
    A3D_ASSIGN_OR_RETURN(const std::string text, blobs_->ReadAll(files.at("rois").sha256()));
    A3D_ASSIGN_OR_RETURN(const std::string filtered, RemoveRoiFromModelRoisJson(text, roi_id));
    A3D_ASSIGN_OR_RETURN((*kept.mutable_files())["rois"], StoreBytesLocked(filtered, study_id, "application/json"));
  }
  kept.mutable_files()->erase("mesh_rois");
  kept.set_source(pb::ROI_SOURCE_MANUAL);
  kept.set_updated_unix_ns(Now());
  A3D_RETURN_IF_ERROR(db_->Transaction([&] { return SaveModelRois(kept); }));
  return LoadModelRois(model);
}

absl::StatusOr<pb::ModelRois> ServiceImpl::DeleteModelRois(const Principal& principal, const pb::DeleteModelRoisRequest& request) {
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(const pb::Model model, LoadModel(request.model_id().value()));
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kWriteAnalysis, model.study_id().value()));
  pb::ModelRois none;
  *none.mutable_model_id() = model.id();
  A3D_RETURN_IF_ERROR(db_->Transaction([&] { return SaveModelRois(none); }));
  return LoadModelRois(model);
}

absl::StatusOr<std::optional<pb::BlobRef>> ServiceImpl::ModelManualRois(int64_t model_id) {
  A3D_ASSIGN_OR_RETURN(Statement query, db_->Prepare("SELECT rois3d_sha256 FROM model_manual_rois WHERE model_id = ?"));
  query.Bind(1, model_id);
  A3D_ASSIGN_OR_RETURN(const bool found, query.Step());
  if (!found) return std::optional<pb::BlobRef>();
  A3D_ASSIGN_OR_RETURN(pb::BlobRef blob, LoadBlob(query.ColumnText(0)));
  return std::optional<pb::BlobRef>(std::move(blob));
}

absl::StatusOr<pb::ModelRois> ServiceImpl::SetModelManualRois(const Principal& principal,
                                                              const pb::SetModelManualRoisRequest& request) {
  pb::Model model;
  pb::BlobRef rois3d;
  std::set<int64_t> defined;
  {
    std::lock_guard lock(mu_);
    A3D_ASSIGN_OR_RETURN(model, LoadModel(request.model_id().value()));
    A3D_RETURN_IF_ERROR(Authorize(principal, Action::kWriteAnalysis, model.study_id().value()));
    if (request.rois3d().sha256().empty()) return absl::InvalidArgumentError("rois3d is missing: upload rois3d.json first");
    A3D_ASSIGN_OR_RETURN(rois3d, RequireStudyBlob(request.rois3d().sha256(), model.study_id().value()));
    A3D_ASSIGN_OR_RETURN(const pb::RoiDefinitions definitions, LoadRoiDefinitions(model.study_id().value()));
    for (const pb::Roi& roi : definitions.rois()) defined.insert(roi.id().value());
  }
  A3D_ASSIGN_OR_RETURN(const std::string text, blobs_->ReadAll(rois3d.sha256()));
  A3D_ASSIGN_OR_RETURN(const std::vector<int64_t> ids, ParseManualRois3dJson(text, "rois3d.json"));
  for (const int64_t id : ids) {
    if (!defined.empty() && !defined.count(id)) {
      return absl::InvalidArgumentError(absl::StrCat("rois3d.json: ROI ", id, " is not among the ROI definitions of study ",
                                                     model.study_id().value()));
    }
  }
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(Statement upsert,
                       db_->Prepare("INSERT OR REPLACE INTO model_manual_rois (model_id, study_id, rois3d_sha256, "
                                    "roi_ids_json, updated_unix_ns) VALUES (?, ?, ?, ?, ?)"));
  upsert.Bind(1, model.id().value()).Bind(2, model.study_id().value()).Bind(3, rois3d.sha256())
      .Bind(4, nlohmann::json(ids).dump()).Bind(5, Now());
  A3D_RETURN_IF_ERROR(upsert.Run());
  return LoadModelRois(model);
}

absl::StatusOr<pb::ModelRois> ServiceImpl::DeleteModelManualRois(const Principal& principal,
                                                                 const pb::DeleteModelManualRoisRequest& request) {
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(const pb::Model model, LoadModel(request.model_id().value()));
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kWriteAnalysis, model.study_id().value()));
  A3D_ASSIGN_OR_RETURN(const std::optional<pb::BlobRef> manual, ModelManualRois(model.id().value()));
  if (!manual) return absl::NotFoundError(absl::StrCat("model ", model.id().value(), " has no manual 3D ROIs"));
  A3D_ASSIGN_OR_RETURN(Statement remove, db_->Prepare("DELETE FROM model_manual_rois WHERE model_id = ?"));
  remove.Bind(1, model.id().value());
  A3D_RETURN_IF_ERROR(remove.Run());
  return LoadModelRois(model);
}

}  // namespace a3d::server

// Studies, participants, scans, recordings and models.
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/util/status.h"
#include "proto/rpc/blob_transfer.h"
#include "server/service/service_impl.h"

namespace a3d::server {

namespace {

absl::Status RequireName(const std::string& name, std::string_view what) {
  if (name.empty()) return absl::InvalidArgumentError(absl::StrCat(ToAbsl(what), " is empty"));
  if (name.size() > 200) return absl::InvalidArgumentError(absl::StrCat(ToAbsl(what), " is longer than 200 characters"));
  for (unsigned char c : name) {
    if (c < 0x20) return absl::InvalidArgumentError(absl::StrCat(ToAbsl(what), " '", name, "' contains a control character"));
  }
  return absl::OkStatus();
}

// Integers exactly when the JSON has them as integers (nanosecond timestamps exceed a
// double's 53 bits), else rounded from a double.
int64_t JsonInt64(const nlohmann::json& j, const char* key) {
  if (!j.contains(key)) return 0;
  const nlohmann::json& value = j[key];
  if (value.is_number_integer()) return value.get<int64_t>();
  if (value.is_number()) return static_cast<int64_t>(value.get<double>());
  return 0;
}

// Fills the typed summary fields of a capture from the ingest summary (a3d inspect --json).
void FillTimingStats(const nlohmann::json& j, pb::TimingStats* stats) {
  if (!j.is_object()) return;
  stats->set_count(j.value("count", int64_t{0}));
  stats->set_first_timestamp_ns(JsonInt64(j, "first_timestamp_ns"));
  stats->set_last_timestamp_ns(JsonInt64(j, "last_timestamp_ns"));
  stats->set_duration_s(j.value("duration_s", 0.0));
  stats->set_rate_hz(j.value("rate_hz", 0.0));
  stats->set_gaps(j.value("gaps", int64_t{0}));
  stats->set_longest_interval_s(j.value("longest_interval_s", 0.0));
}

void FillCamera(const nlohmann::json& j, pb::CameraModel* camera) {
  if (!j.is_object()) return;
  camera->set_model(j.value("model", std::string()));
  camera->set_width(j.value("width", 0));
  camera->set_height(j.value("height", 0));
  camera->set_fx(j.value("fx", 0.0));
  camera->set_fy(j.value("fy", 0.0));
  camera->set_cx(j.value("cx", 0.0));
  camera->set_cy(j.value("cy", 0.0));
  if (j.contains("distortion") && j["distortion"].is_array()) {
    for (const auto& d : j["distortion"]) {
      if (d.is_number()) camera->add_distortion(d.get<double>());
    }
  }
}

nlohmann::json ParseSummary(const std::string& text) {
  if (text.empty()) return nlohmann::json();
  return nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
}

}  // namespace

// ---------------------------------------------------------------------------- paging

absl::StatusOr<int64_t> ParsePageToken(const std::string& token) {
  if (token.empty()) return 0;
  int64_t after = 0;
  for (char c : token) {
    if (c < '0' || c > '9') return absl::InvalidArgumentError(absl::StrCat("page_token '", token, "' is not one this server issued"));
    after = after * 10 + (c - '0');
  }
  return after;
}

int PageSize(const pb::PageRequest& page) {
  constexpr int kDefaultPageSize = 100;
  constexpr int kMaxPageSize = 1000;
  if (page.page_size() <= 0) return kDefaultPageSize;
  return std::min(page.page_size(), kMaxPageSize);
}

// ---------------------------------------------------------------------------- loaders

absl::Status ServiceImpl::RequireStudyExists(int64_t study_id) {
  return LoadStudy(study_id).status();
}

absl::StatusOr<pb::Study> ServiceImpl::LoadStudy(int64_t study_id) {
  if (study_id <= 0) return absl::InvalidArgumentError("study id is missing (want an id > 0)");
  A3D_ASSIGN_OR_RETURN(Statement query,
                       db_->Prepare("SELECT name, description, created_unix_ns FROM studies WHERE id = ?"));
  query.Bind(1, study_id);
  A3D_ASSIGN_OR_RETURN(bool found, query.Step());
  if (!found) return absl::NotFoundError(absl::StrCat("study ", study_id, " does not exist"));
  pb::Study study;
  study.mutable_id()->set_value(study_id);
  study.set_name(query.ColumnText(0));
  study.set_description(query.ColumnText(1));
  study.set_created_unix_ns(query.ColumnInt64(2));
  return study;
}

absl::StatusOr<pb::Participant> ServiceImpl::LoadParticipant(int64_t id) {
  A3D_ASSIGN_OR_RETURN(Statement query,
                       db_->Prepare("SELECT study_id, label, created_unix_ns FROM participants WHERE id = ?"));
  query.Bind(1, id);
  A3D_ASSIGN_OR_RETURN(bool found, query.Step());
  if (!found) return absl::NotFoundError(absl::StrCat("participant ", id, " does not exist"));
  pb::Participant participant;
  participant.mutable_id()->set_value(id);
  participant.mutable_study_id()->set_value(query.ColumnInt64(0));
  participant.set_label(query.ColumnText(1));
  participant.set_created_unix_ns(query.ColumnInt64(2));
  return participant;
}

absl::StatusOr<pb::Scan> ServiceImpl::LoadScan(int64_t id) {
  A3D_ASSIGN_OR_RETURN(Statement query,
                       db_->Prepare("SELECT study_id, name, tree_sha256, state, invalid_reason, ingest_job_id, "
                                    "summary_json, created_unix_ns FROM scans WHERE id = ?"));
  query.Bind(1, id);
  A3D_ASSIGN_OR_RETURN(bool found, query.Step());
  if (!found) return absl::NotFoundError(absl::StrCat("scan ", id, " does not exist"));
  pb::Scan scan;
  scan.mutable_id()->set_value(id);
  scan.mutable_study_id()->set_value(query.ColumnInt64(0));
  scan.set_name(query.ColumnText(1));
  const std::string tree_sha = query.ColumnText(2);
  scan.set_state(static_cast<pb::CaptureState>(query.ColumnInt64(3)));
  scan.set_invalid_reason(query.ColumnText(4));
  if (!query.ColumnIsNull(5)) scan.mutable_ingest_job_id()->set_value(query.ColumnInt64(5));
  const std::string summary_text = query.ColumnText(6);
  scan.set_created_unix_ns(query.ColumnInt64(7));
  A3D_ASSIGN_OR_RETURN(*scan.mutable_tree(), LoadBlob(tree_sha));
  if (!summary_text.empty()) {
    A3D_RETURN_IF_ERROR(FromJson(summary_text, scan.mutable_summary(), "scan summary"));
    const nlohmann::json summary = ParseSummary(summary_text);
    if (summary.is_object()) {
      if (summary.contains("frames") && summary["frames"].is_object()) {
        scan.set_frame_count(summary["frames"].value("associated", int64_t{0}));
      }
      if (summary.contains("intrinsics")) FillCamera(summary["intrinsics"], scan.mutable_camera());
    }
  }
  return scan;
}

absl::StatusOr<pb::Recording> ServiceImpl::LoadRecording(int64_t id) {
  A3D_ASSIGN_OR_RETURN(Statement query,
                       db_->Prepare("SELECT study_id, participant_id, name, tree_sha256, state, invalid_reason, "
                                    "ingest_job_id, summary_json, created_unix_ns FROM recordings WHERE id = ?"));
  query.Bind(1, id);
  A3D_ASSIGN_OR_RETURN(bool found, query.Step());
  if (!found) return absl::NotFoundError(absl::StrCat("recording ", id, " does not exist"));
  pb::Recording recording;
  recording.mutable_id()->set_value(id);
  recording.mutable_study_id()->set_value(query.ColumnInt64(0));
  recording.mutable_participant_id()->set_value(query.ColumnInt64(1));
  recording.set_name(query.ColumnText(2));
  const std::string tree_sha = query.ColumnText(3);
  recording.set_state(static_cast<pb::CaptureState>(query.ColumnInt64(4)));
  recording.set_invalid_reason(query.ColumnText(5));
  if (!query.ColumnIsNull(6)) recording.mutable_ingest_job_id()->set_value(query.ColumnInt64(6));
  const std::string summary_text = query.ColumnText(7);
  recording.set_created_unix_ns(query.ColumnInt64(8));
  A3D_ASSIGN_OR_RETURN(*recording.mutable_tree(), LoadBlob(tree_sha));
  if (!summary_text.empty()) {
    A3D_RETURN_IF_ERROR(FromJson(summary_text, recording.mutable_summary(), "recording summary"));
    const nlohmann::json summary = ParseSummary(summary_text);
    if (summary.is_object()) {
      recording.set_source_format(summary.value("source_format", std::string()));
      if (summary.contains("gaze")) {
        FillTimingStats(summary["gaze"], recording.mutable_gaze());
        recording.set_valid_gaze_samples(summary["gaze"].value("valid", int64_t{0}));
      }
      if (summary.contains("scene_frames")) FillTimingStats(summary["scene_frames"], recording.mutable_scene_frames());
      if (summary.contains("scene_camera")) FillCamera(summary["scene_camera"], recording.mutable_scene_camera());
    }
  }
  return recording;
}

absl::StatusOr<std::vector<int64_t>> ServiceImpl::QueryIds(std::string_view sql, int64_t parameter) {
  A3D_ASSIGN_OR_RETURN(Statement query, db_->Prepare(sql));
  query.Bind(1, parameter);
  std::vector<int64_t> ids;
  while (true) {
    A3D_ASSIGN_OR_RETURN(bool row, query.Step());
    if (!row) break;
    ids.push_back(query.ColumnInt64(0));
  }
  return ids;
}

absl::StatusOr<int64_t> ServiceImpl::QueueIngestJob(int64_t study_id, const pb::JobSubject& subject,
                                                    const std::string& tree_sha256, std::string_view table,
                                                    int64_t row_id) {
  A3D_ASSIGN_OR_RETURN(pb::BlobRef tree, LoadBlob(tree_sha256));
  A3D_ASSIGN_OR_RETURN(pb::Job job, InsertJob(study_id, "ingest", subject, {{"tree", tree}}, {},
                                              options_.default_max_attempts, "{}"));
  A3D_ASSIGN_OR_RETURN(Statement link,
                       db_->Prepare(absl::StrCat("UPDATE ", ToAbsl(table), " SET ingest_job_id = ? WHERE id = ?")));
  link.Bind(1, job.id().value()).Bind(2, row_id);
  A3D_RETURN_IF_ERROR(link.Run());
  return job.id().value();
}

// ---------------------------------------------------------------------------- studies

absl::StatusOr<pb::Study> ServiceImpl::CreateStudy(const Principal& principal, const pb::CreateStudyRequest& request) {
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kAdmin, 0));
  A3D_RETURN_IF_ERROR(RequireName(request.name(), "study name"));
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(Statement insert,
                       db_->Prepare("INSERT INTO studies (name, description, created_unix_ns) VALUES (?, ?, ?)"));
  insert.Bind(1, request.name()).Bind(2, request.description()).Bind(3, Now());
  absl::Status status = insert.Run();
  if (absl::IsAlreadyExists(status)) {
    return absl::AlreadyExistsError(absl::StrCat("a study named '", request.name(), "' already exists"));
  }
  A3D_RETURN_IF_ERROR(status);
  return LoadStudy(db_->LastInsertRowId());
}

absl::StatusOr<pb::Study> ServiceImpl::GetStudy(const Principal& principal, const pb::GetStudyRequest& request) {
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kReadStudy, request.id().value()));
  std::lock_guard lock(mu_);
  return LoadStudy(request.id().value());
}

absl::StatusOr<pb::ListStudiesResponse> ServiceImpl::ListStudies(const Principal& principal,
                                                                 const pb::ListStudiesRequest& request) {
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kReadStudy, 0));
  A3D_ASSIGN_OR_RETURN(int64_t after, ParsePageToken(request.page().page_token()));
  const int page_size = PageSize(request.page());
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(Statement query, db_->Prepare("SELECT id FROM studies WHERE id > ? ORDER BY id"));
  query.Bind(1, after);
  pb::ListStudiesResponse response;
  std::vector<int64_t> ids;
  while (true) {
    A3D_ASSIGN_OR_RETURN(bool row, query.Step());
    if (!row) break;
    const int64_t id = query.ColumnInt64(0);
    if (!Authorize(principal, Action::kReadStudy, id).ok()) continue;  // out of scope: invisible
    if (static_cast<int>(ids.size()) == page_size) {
      response.set_next_page_token(std::to_string(ids.back()));
      break;
    }
    ids.push_back(id);
  }
  for (int64_t id : ids) {
    A3D_ASSIGN_OR_RETURN(*response.add_studies(), LoadStudy(id));
  }
  return response;
}

// ---------------------------------------------------------------------------- participants

absl::StatusOr<pb::Participant> ServiceImpl::CreateParticipant(const Principal& principal,
                                                               const pb::CreateParticipantRequest& request) {
  const int64_t study_id = request.study_id().value();
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kWriteCaptures, study_id));
  A3D_RETURN_IF_ERROR(RequireName(request.label(), "participant label"));
  std::lock_guard lock(mu_);
  A3D_RETURN_IF_ERROR(RequireStudyExists(study_id));
  A3D_ASSIGN_OR_RETURN(Statement insert,
                       db_->Prepare("INSERT INTO participants (study_id, label, created_unix_ns) VALUES (?, ?, ?)"));
  insert.Bind(1, study_id).Bind(2, request.label()).Bind(3, Now());
  absl::Status status = insert.Run();
  if (absl::IsAlreadyExists(status)) {
    return absl::AlreadyExistsError(absl::StrCat("study ", study_id, " already has a participant '",
                                                 request.label(), "'"));
  }
  A3D_RETURN_IF_ERROR(status);
  return LoadParticipant(db_->LastInsertRowId());
}

absl::StatusOr<pb::ListParticipantsResponse> ServiceImpl::ListParticipants(
    const Principal& principal, const pb::ListParticipantsRequest& request) {
  const int64_t study_id = request.study_id().value();
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kReadStudy, study_id));
  std::lock_guard lock(mu_);
  A3D_RETURN_IF_ERROR(RequireStudyExists(study_id));
  A3D_ASSIGN_OR_RETURN(std::vector<int64_t> ids, QueryIds("SELECT id FROM participants WHERE study_id = ? ORDER BY id", study_id));
  pb::ListParticipantsResponse response;
  for (int64_t id : ids) {
    A3D_ASSIGN_OR_RETURN(*response.add_participants(), LoadParticipant(id));
  }
  return response;
}

// ---------------------------------------------------------------------------- scans and recordings

absl::StatusOr<pb::Scan> ServiceImpl::CreateScan(const Principal& principal, const pb::CreateScanRequest& request) {
  return RegisterScan(principal, request, nullptr);
}

absl::StatusOr<pb::Scan> ServiceImpl::RegisterScan(const Principal& principal, const pb::CreateScanRequest& request,
                                                   const FinishingCapture* capture) {
  const int64_t study_id = request.study_id().value();
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kWriteCaptures, study_id));
  const std::string name = request.name().empty() ? "scan" : request.name();
  A3D_RETURN_IF_ERROR(RequireName(name, "scan name"));
  int64_t scan_id = 0;
  {
    std::lock_guard lock(mu_);
    A3D_RETURN_IF_ERROR(db_->Transaction([&]() -> absl::Status {
      A3D_RETURN_IF_ERROR(RequireStudyExists(study_id));
      A3D_RETURN_IF_ERROR(RequireStoredTree(request.tree(), study_id));
      A3D_ASSIGN_OR_RETURN(Statement insert,
                           db_->Prepare("INSERT INTO scans (study_id, name, tree_sha256, state, created_unix_ns) "
                                        "VALUES (?, ?, ?, ?, ?)"));
      insert.Bind(1, study_id).Bind(2, name).Bind(3, request.tree().sha256())
          .Bind(4, static_cast<int64_t>(pb::CAPTURE_STATE_REGISTERED)).Bind(5, Now());
      A3D_RETURN_IF_ERROR(insert.Run());
      scan_id = db_->LastInsertRowId();
      pb::JobSubject subject;
      subject.mutable_scan_id()->set_value(scan_id);
      A3D_ASSIGN_OR_RETURN(int64_t job_id, QueueIngestJob(study_id, subject, request.tree().sha256(), "scans", scan_id));
      return capture == nullptr ? absl::OkStatus() : MarkCaptureFinished(*capture, subject, job_id);
    }));
    NotifyJobChange();
    return LoadScan(scan_id);
  }
}

absl::StatusOr<pb::Scan> ServiceImpl::GetScan(const Principal& principal, const pb::GetScanRequest& request) {
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(pb::Scan scan, LoadScan(request.id().value()));
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kReadStudy, scan.study_id().value()));
  return scan;
}

absl::StatusOr<pb::ListScansResponse> ServiceImpl::ListScans(const Principal& principal,
                                                             const pb::ListScansRequest& request) {
  const int64_t study_id = request.study_id().value();
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kReadStudy, study_id));
  std::lock_guard lock(mu_);
  A3D_RETURN_IF_ERROR(RequireStudyExists(study_id));
  A3D_ASSIGN_OR_RETURN(std::vector<int64_t> ids, QueryIds("SELECT id FROM scans WHERE study_id = ? ORDER BY id", study_id));
  pb::ListScansResponse response;
  for (int64_t id : ids) {
    A3D_ASSIGN_OR_RETURN(*response.add_scans(), LoadScan(id));
  }
  return response;
}

absl::StatusOr<pb::Recording> ServiceImpl::CreateRecording(const Principal& principal,
                                                           const pb::CreateRecordingRequest& request) {
  return RegisterRecording(principal, request, nullptr);
}

absl::StatusOr<pb::Recording> ServiceImpl::RegisterRecording(const Principal& principal,
                                                             const pb::CreateRecordingRequest& request,
                                                             const FinishingCapture* capture) {
  const int64_t study_id = request.study_id().value();
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kWriteCaptures, study_id));
  const std::string name = request.name().empty() ? "recording" : request.name();
  A3D_RETURN_IF_ERROR(RequireName(name, "recording name"));
  int64_t recording_id = 0;
  std::lock_guard lock(mu_);
  A3D_RETURN_IF_ERROR(db_->Transaction([&]() -> absl::Status {
    A3D_RETURN_IF_ERROR(RequireStudyExists(study_id));
    A3D_ASSIGN_OR_RETURN(pb::Participant participant, LoadParticipant(request.participant_id().value()));
    if (participant.study_id().value() != study_id) {
      return absl::InvalidArgumentError(absl::StrCat("participant ", participant.id().value(), " ('",
                                                     participant.label(), "') belongs to study ",
                                                     participant.study_id().value(), ", not ", study_id));
    }
    A3D_RETURN_IF_ERROR(RequireStoredTree(request.tree(), study_id));
    A3D_ASSIGN_OR_RETURN(Statement insert,
                         db_->Prepare("INSERT INTO recordings (study_id, participant_id, name, tree_sha256, state, "
                                      "created_unix_ns) VALUES (?, ?, ?, ?, ?, ?)"));
    insert.Bind(1, study_id).Bind(2, participant.id().value()).Bind(3, name).Bind(4, request.tree().sha256())
        .Bind(5, static_cast<int64_t>(pb::CAPTURE_STATE_REGISTERED)).Bind(6, Now());
    A3D_RETURN_IF_ERROR(insert.Run());
    recording_id = db_->LastInsertRowId();
    pb::JobSubject subject;
    subject.mutable_recording_id()->set_value(recording_id);
    A3D_ASSIGN_OR_RETURN(int64_t job_id,
                         QueueIngestJob(study_id, subject, request.tree().sha256(), "recordings", recording_id));
    return capture == nullptr ? absl::OkStatus() : MarkCaptureFinished(*capture, subject, job_id);
  }));
  NotifyJobChange();
  return LoadRecording(recording_id);
}

absl::StatusOr<pb::Recording> ServiceImpl::GetRecording(const Principal& principal,
                                                        const pb::GetRecordingRequest& request) {
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(pb::Recording recording, LoadRecording(request.id().value()));
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kReadStudy, recording.study_id().value()));
  return recording;
}

absl::StatusOr<pb::ListRecordingsResponse> ServiceImpl::ListRecordings(const Principal& principal,
                                                                       const pb::ListRecordingsRequest& request) {
  const int64_t study_id = request.study_id().value();
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kReadStudy, study_id));
  std::lock_guard lock(mu_);
  A3D_RETURN_IF_ERROR(RequireStudyExists(study_id));
  A3D_ASSIGN_OR_RETURN(std::vector<int64_t> ids, QueryIds("SELECT id FROM recordings WHERE study_id = ? ORDER BY id", study_id));
  pb::ListRecordingsResponse response;
  for (int64_t id : ids) {
    A3D_ASSIGN_OR_RETURN(*response.add_recordings(), LoadRecording(id));
  }
  return response;
}

// ---------------------------------------------------------------------------- models

absl::StatusOr<pb::ListModelsResponse> ServiceImpl::ListModels(const Principal& principal,
                                                               const pb::ListModelsRequest& request) {
  const int64_t study_id = request.study_id().value();
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kReadStudy, study_id));
  std::lock_guard lock(mu_);
  A3D_RETURN_IF_ERROR(RequireStudyExists(study_id));
  A3D_ASSIGN_OR_RETURN(Statement query, db_->Prepare("SELECT id, model_json FROM models WHERE study_id = ? ORDER BY id"));
  query.Bind(1, study_id);
  pb::ListModelsResponse response;
  while (true) {
    A3D_ASSIGN_OR_RETURN(bool row, query.Step());
    if (!row) break;
    pb::Model* model = response.add_models();
    A3D_RETURN_IF_ERROR(FromJson(query.ColumnText(1), model, "model"));
    model->mutable_id()->set_value(query.ColumnInt64(0));
  }
  return response;
}

}  // namespace a3d::server

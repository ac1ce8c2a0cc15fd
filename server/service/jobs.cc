// The job queue: typed jobs with a dependency DAG, leases with expiry and heartbeat,
// progress, bounded retries, cancellation.
#include <algorithm>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include <nlohmann/json.hpp>

#include "core/util/logging.h"
#include "core/util/status.h"
#include "server/service/service_impl.h"

namespace a3d::server {

namespace {

// Stages the server knows how to queue; workers advertise which of them they run. Later
// issues append here (and register the stage in workers/).
const std::set<std::string>& KnownJobTypes() {
  static const std::set<std::string> types = {"ingest",   "build-model", "fuse-mesh",  "localize-recording",
                                              "map-gaze", "detect-rois", "project-rois"};
  return types;
}

bool IsFinal(pb::JobState state) {
  return state == pb::JOB_STATE_SUCCEEDED || state == pb::JOB_STATE_FAILED || state == pb::JOB_STATE_CANCELLED;
}

constexpr char kJobColumns[] =
    "id, study_id, type, subject_json, inputs_json, parameters_json, state, progress_fraction, progress_message, "
    "attempts, max_attempts, last_error, outputs_json, result_summary_json, worker_id, created_unix_ns, "
    "updated_unix_ns, cancel_requested, version, lease_token, lease_expires_unix_ns";

// map<string, BlobRef> columns are stored as the JSON of a Job with only that map set.
std::string MapToJson(const std::map<std::string, pb::BlobRef>& blobs, bool outputs) {
  pb::Job holder;
  for (const auto& [key, blob] : blobs) {
    (*(outputs ? holder.mutable_outputs() : holder.mutable_inputs()))[key] = blob;
  }
  return ToJson(holder);
}

}  // namespace

struct JobRow {
  pb::Job job;
  std::string lease_token;
  int64_t lease_expires_unix_ns = 0;
};

static absl::StatusOr<JobRow> ReadJobRow(Statement& query) {
  JobRow row;
  pb::Job& job = row.job;
  job.mutable_id()->set_value(query.ColumnInt64(0));
  job.mutable_study_id()->set_value(query.ColumnInt64(1));
  job.set_type(query.ColumnText(2));
  A3D_RETURN_IF_ERROR(FromJson(query.ColumnText(3), job.mutable_subject(), "job subject"));
  pb::Job inputs;
  A3D_RETURN_IF_ERROR(FromJson(query.ColumnText(4), &inputs, "job inputs"));
  *job.mutable_inputs() = inputs.inputs();
  A3D_RETURN_IF_ERROR(FromJson(query.ColumnText(5), job.mutable_parameters(), "job parameters"));
  job.set_state(static_cast<pb::JobState>(query.ColumnInt64(6)));
  job.set_progress_fraction(query.ColumnDouble(7));
  job.set_progress_message(query.ColumnText(8));
  job.set_attempts(static_cast<int32_t>(query.ColumnInt64(9)));
  job.set_max_attempts(static_cast<int32_t>(query.ColumnInt64(10)));
  job.set_last_error(query.ColumnText(11));
  pb::Job outputs;
  A3D_RETURN_IF_ERROR(FromJson(query.ColumnText(12), &outputs, "job outputs"));
  *job.mutable_outputs() = outputs.outputs();
  A3D_RETURN_IF_ERROR(FromJson(query.ColumnText(13), job.mutable_result_summary(), "job result summary"));
  job.set_worker_id(query.ColumnText(14));
  job.set_created_unix_ns(query.ColumnInt64(15));
  job.set_updated_unix_ns(query.ColumnInt64(16));
  job.set_cancel_requested(query.ColumnInt64(17) != 0);
  job.set_version(query.ColumnInt64(18));
  row.lease_token = query.ColumnText(19);
  row.lease_expires_unix_ns = query.ColumnInt64(20);
  return row;
}

static absl::StatusOr<JobRow> LoadJobRow(Database& db, int64_t id) {
  A3D_ASSIGN_OR_RETURN(Statement query, db.Prepare(absl::StrCat("SELECT ", kJobColumns, " FROM jobs WHERE id = ?")));
  query.Bind(1, id);
  A3D_ASSIGN_OR_RETURN(bool found, query.Step());
  if (!found) return absl::NotFoundError(absl::StrCat("job ", id, " does not exist"));
  A3D_ASSIGN_OR_RETURN(JobRow row, ReadJobRow(query));
  A3D_ASSIGN_OR_RETURN(Statement deps, db.Prepare("SELECT depends_on FROM job_dependencies WHERE job_id = ? ORDER BY depends_on"));
  deps.Bind(1, id);
  while (true) {
    A3D_ASSIGN_OR_RETURN(bool dep, deps.Step());
    if (!dep) break;
    row.job.add_depends_on()->set_value(deps.ColumnInt64(0));
  }
  return row;
}

absl::StatusOr<pb::Job> ServiceImpl::LoadJob(int64_t id) {
  A3D_ASSIGN_OR_RETURN(JobRow row, LoadJobRow(*db_, id));
  return row.job;
}

absl::StatusOr<pb::Job> ServiceImpl::InsertJob(int64_t study_id, const std::string& type, const pb::JobSubject& subject,
                                               const std::map<std::string, pb::BlobRef>& inputs,
                                               const std::vector<int64_t>& depends_on, int max_attempts,
                                               const std::string& parameters_json) {
  A3D_ASSIGN_OR_RETURN(Statement insert,
                       db_->Prepare("INSERT INTO jobs (study_id, type, subject_json, inputs_json, parameters_json, state, "
                                    "max_attempts, created_unix_ns, updated_unix_ns) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)"));
  insert.Bind(1, study_id).Bind(2, type).Bind(3, ToJson(subject)).Bind(4, MapToJson(inputs, false))
      .Bind(5, parameters_json).Bind(6, static_cast<int64_t>(pb::JOB_STATE_QUEUED)).Bind(7, max_attempts)
      .Bind(8, Now()).Bind(9, Now());
  A3D_RETURN_IF_ERROR(insert.Run());
  const int64_t job_id = db_->LastInsertRowId();
  for (int64_t dep : depends_on) {
    A3D_ASSIGN_OR_RETURN(Statement link, db_->Prepare("INSERT OR IGNORE INTO job_dependencies (job_id, depends_on) VALUES (?, ?)"));
    link.Bind(1, job_id).Bind(2, dep);
    A3D_RETURN_IF_ERROR(link.Run());
  }
  return LoadJob(job_id);
}

absl::Status ServiceImpl::UpdateJobState(int64_t job_id, pb::JobState state, const std::string& last_error) {
  A3D_ASSIGN_OR_RETURN(Statement update,
                       db_->Prepare("UPDATE jobs SET state = ?, last_error = CASE WHEN ? = '' THEN last_error ELSE ? END, "
                                    "lease_token = '', updated_unix_ns = ?, version = version + 1 WHERE id = ?"));
  update.Bind(1, static_cast<int64_t>(state)).Bind(2, last_error).Bind(3, last_error).Bind(4, Now()).Bind(5, job_id);
  return update.Run();
}

// A job whose dependency failed or was cancelled can never run: it fails, and so do its
// own dependents, naming the root cause.
absl::Status ServiceImpl::FailDependents(int64_t job_id, const std::string& reason) {
  A3D_ASSIGN_OR_RETURN(Statement query,
                       db_->Prepare("SELECT j.id FROM job_dependencies d JOIN jobs j ON j.id = d.job_id "
                                    "WHERE d.depends_on = ? AND j.state IN (1, 2)"));
  query.Bind(1, job_id);
  std::vector<int64_t> dependents;
  while (true) {
    A3D_ASSIGN_OR_RETURN(bool row, query.Step());
    if (!row) break;
    dependents.push_back(query.ColumnInt64(0));
  }
  for (int64_t dependent : dependents) {
    const std::string error = absl::StrCat("dependency job ", job_id, " did not succeed: ", reason);
    A3D_RETURN_IF_ERROR(UpdateJobState(dependent, pb::JOB_STATE_FAILED, error));
    A3D_ASSIGN_OR_RETURN(pb::Job job, LoadJob(dependent));
    A3D_RETURN_IF_ERROR(OnJobFailedFinally(job, error));
    A3D_RETURN_IF_ERROR(FailDependents(dependent, reason));
  }
  return absl::OkStatus();
}

absl::Status ServiceImpl::FailQueuedJob(const pb::Job& job, const std::string& error) {
  A3D_RETURN_IF_ERROR(UpdateJobState(job.id().value(), pb::JOB_STATE_FAILED, error));
  A3D_RETURN_IF_ERROR(OnJobFailedFinally(job, error));
  return FailDependents(job.id().value(), error);
}

absl::Status ServiceImpl::ExpireLeases() {
  A3D_ASSIGN_OR_RETURN(Statement query,
                       db_->Prepare("SELECT id, worker_id, attempts, max_attempts, cancel_requested FROM jobs "
                                    "WHERE state = 2 AND lease_expires_unix_ns < ?"));
  query.Bind(1, Now());
  struct Expired { int64_t id; std::string worker; int64_t attempts, max_attempts; bool cancel; };
  std::vector<Expired> expired;
  while (true) {
    A3D_ASSIGN_OR_RETURN(bool row, query.Step());
    if (!row) break;
    expired.push_back({query.ColumnInt64(0), query.ColumnText(1), query.ColumnInt64(2), query.ColumnInt64(3),
                       query.ColumnInt64(4) != 0});
  }
  if (expired.empty()) return absl::OkStatus();
  A3D_RETURN_IF_ERROR(db_->Transaction([&]() -> absl::Status {
    for (const Expired& e : expired) {
      const std::string error = absl::StrCat("lease of worker '", e.worker, "' expired (no heartbeat) during attempt ",
                                             e.attempts, " of ", e.max_attempts);
      if (e.cancel) {
        A3D_RETURN_IF_ERROR(UpdateJobState(e.id, pb::JOB_STATE_CANCELLED, error));
        A3D_RETURN_IF_ERROR(FailDependents(e.id, "it was cancelled"));
      } else if (e.attempts >= e.max_attempts) {
        A3D_RETURN_IF_ERROR(UpdateJobState(e.id, pb::JOB_STATE_FAILED, error));
        A3D_ASSIGN_OR_RETURN(pb::Job job, LoadJob(e.id));
        A3D_RETURN_IF_ERROR(OnJobFailedFinally(job, error));
        A3D_RETURN_IF_ERROR(FailDependents(e.id, error));
      } else {
        A3D_RETURN_IF_ERROR(UpdateJobState(e.id, pb::JOB_STATE_QUEUED, error));
      }
      A3D_LOG_INFO("job {}: {}", e.id, error);
    }
    return absl::OkStatus();
  }));
  NotifyJobChange();
  return absl::OkStatus();
}

absl::StatusOr<pb::Job> ServiceImpl::SubmitJob(const Principal& principal, const pb::SubmitJobRequest& request) {
  if (!KnownJobTypes().count(request.type())) {
    return absl::InvalidArgumentError(absl::StrCat("unknown job type '", request.type(), "'; this server runs: ",
                                                   absl::StrJoin(KnownJobTypes(), ", ")));
  }
  if (request.max_attempts() < 0 || request.max_attempts() > 100) {
    return absl::InvalidArgumentError(absl::StrCat("max_attempts ", request.max_attempts(), " is outside 0..100"));
  }
  std::lock_guard lock(mu_);
  int64_t study_id = 0;
  std::map<std::string, pb::BlobRef> inputs;
  const pb::JobSubject& subject = request.subject();
  switch (subject.subject_case()) {
    case pb::JobSubject::kScanId: {
      A3D_ASSIGN_OR_RETURN(pb::Scan scan, LoadScan(subject.scan_id().value()));
      study_id = scan.study_id().value();
      inputs["tree"] = scan.tree();
      break;
    }
    case pb::JobSubject::kRecordingId: {
      A3D_ASSIGN_OR_RETURN(pb::Recording recording, LoadRecording(subject.recording_id().value()));
      study_id = recording.study_id().value();
      inputs["tree"] = recording.tree();
      break;
    }
    case pb::JobSubject::kStudyId:
      study_id = subject.study_id().value();
      A3D_RETURN_IF_ERROR(RequireStudyExists(study_id));
      break;
    default:
      return absl::InvalidArgumentError("job subject is missing: set scanId, recordingId or studyId");
  }
  if (request.type() == "ingest" && subject.subject_case() == pb::JobSubject::kStudyId) {
    return absl::InvalidArgumentError("an ingest job works on a scan or a recording, not a whole study");
  }
  if (request.type() == "build-model" && subject.subject_case() != pb::JobSubject::kScanId) {
    return absl::InvalidArgumentError("a build-model job works on a scan (set scanId)");
  }
  if ((request.type() == "fuse-mesh" || request.type() == "detect-rois" || request.type() == "project-rois") &&
      subject.subject_case() != pb::JobSubject::kScanId) {
    return absl::InvalidArgumentError(absl::StrCat("a ", request.type(), " job works on a scan (set scanId)"));
  }
  if ((request.type() == "localize-recording" || request.type() == "map-gaze") &&
      subject.subject_case() != pb::JobSubject::kRecordingId) {
    return absl::InvalidArgumentError(absl::StrCat("a ", request.type(), " job works on a recording (set recordingId)"));
  }
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kWriteAnalysis, study_id));
  std::vector<int64_t> deps;
  for (const pb::JobId& dep : request.depends_on()) {
    A3D_ASSIGN_OR_RETURN(pb::Job dependency, LoadJob(dep.value()));
    if (dependency.study_id().value() != study_id) {
      return absl::InvalidArgumentError(absl::StrCat("dependency job ", dep.value(), " belongs to study ",
                                                     dependency.study_id().value(), ", not ", study_id));
    }
    if (dependency.state() == pb::JOB_STATE_FAILED || dependency.state() == pb::JOB_STATE_CANCELLED) {
      return absl::FailedPreconditionError(absl::StrCat("dependency job ", dep.value(), " already ",
                                                        dependency.state() == pb::JOB_STATE_FAILED ? "failed" : "was cancelled",
                                                        "; the new job could never run"));
    }
    deps.push_back(dep.value());
  }
  // What other jobs made that this one takes (fuse-mesh: the newest model's poses, so it
  // fuses with the SLAM poses), as far as it exists now; resolved again at lease time.
  pb::Job draft;
  draft.set_type(request.type());
  draft.mutable_study_id()->set_value(study_id);
  *draft.mutable_subject() = subject;
  *draft.mutable_parameters() = request.parameters();
  *draft.mutable_depends_on() = request.depends_on();
  A3D_RETURN_IF_ERROR(ResolveJobInputs(draft, /*required=*/false, &inputs));
  const int max_attempts = request.max_attempts() > 0 ? request.max_attempts() : options_.default_max_attempts;
  const std::string parameters = request.has_parameters() ? ToJson(request.parameters()) : "{}";
  pb::Job job;
  A3D_RETURN_IF_ERROR(db_->Transaction([&]() -> absl::Status {
    A3D_ASSIGN_OR_RETURN(job, InsertJob(study_id, request.type(), subject, inputs, deps, max_attempts, parameters));
    return absl::OkStatus();
  }));
  NotifyJobChange();
  return job;
}

absl::StatusOr<pb::Job> ServiceImpl::GetJob(const Principal& principal, const pb::GetJobRequest& request) {
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(pb::Job job, LoadJob(request.id().value()));
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kReadStudy, job.study_id().value()));
  return job;
}

absl::StatusOr<pb::ListJobsResponse> ServiceImpl::ListJobs(const Principal& principal, const pb::ListJobsRequest& request) {
  const int64_t study_id = request.study_id().value();
  if (study_id > 0) A3D_RETURN_IF_ERROR(Authorize(principal, Action::kReadStudy, study_id));
  A3D_ASSIGN_OR_RETURN(int64_t after, ParsePageToken(request.page().page_token()));
  const int page_size = PageSize(request.page());
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(Statement query,
                       db_->Prepare("SELECT id, study_id FROM jobs WHERE id > ? AND (? = 0 OR study_id = ?) "
                                    "AND (? = 0 OR state = ?) ORDER BY id"));
  query.Bind(1, after).Bind(2, study_id).Bind(3, study_id).Bind(4, static_cast<int64_t>(request.state()))
      .Bind(5, static_cast<int64_t>(request.state()));
  std::vector<int64_t> ids;
  pb::ListJobsResponse response;
  while (true) {
    A3D_ASSIGN_OR_RETURN(bool row, query.Step());
    if (!row) break;
    if (!Authorize(principal, Action::kReadStudy, query.ColumnInt64(1)).ok()) continue;
    if (static_cast<int>(ids.size()) == page_size) {
      response.set_next_page_token(std::to_string(ids.back()));
      break;
    }
    ids.push_back(query.ColumnInt64(0));
  }
  for (int64_t id : ids) {
    A3D_ASSIGN_OR_RETURN(*response.add_jobs(), LoadJob(id));
  }
  return response;
}

absl::StatusOr<pb::Job> ServiceImpl::WaitForJobChange(const Principal& principal, const pb::JobId& id,
                                                      int64_t after_version, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  std::unique_lock lock(mu_);
  while (true) {
    A3D_ASSIGN_OR_RETURN(pb::Job job, LoadJob(id.value()));
    A3D_RETURN_IF_ERROR(Authorize(principal, Action::kReadStudy, job.study_id().value()));
    if (job.version() > after_version || shutdown_) return job;
    const int64_t epoch = job_change_epoch_;
    if (!job_changed_.wait_until(lock, deadline, [&] { return job_change_epoch_ != epoch || shutdown_; })) {
      return job;  // timed out: unchanged
    }
  }
}

absl::StatusOr<pb::Job> ServiceImpl::CancelJob(const Principal& principal, const pb::CancelJobRequest& request) {
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(pb::Job job, LoadJob(request.id().value()));
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kWriteAnalysis, job.study_id().value()));
  if (IsFinal(job.state())) {
    return absl::FailedPreconditionError(absl::StrCat("job ", job.id().value(), " already finished (",
                                                      pb::JobState_Name(job.state()), ")"));
  }
  A3D_RETURN_IF_ERROR(db_->Transaction([&]() -> absl::Status {
    if (job.state() == pb::JOB_STATE_QUEUED) {
      A3D_RETURN_IF_ERROR(UpdateJobState(job.id().value(), pb::JOB_STATE_CANCELLED,
                                         absl::StrCat("cancelled by token '", principal.token_name, "'")));
      A3D_RETURN_IF_ERROR(OnJobFailedFinally(job, "its ingest job was cancelled"));
      return FailDependents(job.id().value(), "it was cancelled");
    }
    // Leased: the worker learns it at its next heartbeat and stops.
    A3D_ASSIGN_OR_RETURN(Statement update,
                         db_->Prepare("UPDATE jobs SET cancel_requested = 1, updated_unix_ns = ?, version = version + 1 WHERE id = ?"));
    update.Bind(1, Now()).Bind(2, job.id().value());
    return update.Run();
  }));
  NotifyJobChange();
  return LoadJob(job.id().value());
}

absl::StatusOr<pb::LeaseJobResponse> ServiceImpl::LeaseJob(const Principal& principal, const pb::LeaseJobRequest& request) {
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kWorker, 0));
  if (request.worker_id().empty()) return absl::InvalidArgumentError("worker_id is empty");
  if (request.job_types().empty()) return absl::InvalidArgumentError("job_types is empty: name the stages this worker runs");
  std::chrono::milliseconds lease = request.lease_duration_ms() > 0 ? std::chrono::milliseconds(request.lease_duration_ms())
                                                                    : options_.default_lease;
  lease = std::min(lease, options_.max_lease);
  std::lock_guard lock(mu_);
  A3D_RETURN_IF_ERROR(ExpireLeases());
  std::string placeholders;
  for (int i = 0; i < request.job_types_size(); ++i) absl::StrAppend(&placeholders, i ? ", ?" : "?");
  // Oldest queued job of a type the worker runs whose dependencies all succeeded.
  const std::string next_job_sql = absl::StrCat(
      "SELECT id FROM jobs j WHERE state = 1 AND cancel_requested = 0 AND type IN (", placeholders,
      ") AND NOT EXISTS (SELECT 1 FROM job_dependencies d JOIN jobs p ON p.id = d.depends_on "
      "WHERE d.job_id = j.id AND p.state != 3) ORDER BY id LIMIT 1");
  pb::LeaseJobResponse response;
  int64_t job_id = 0;
  std::map<std::string, pb::BlobRef> inputs;
  // A job whose inputs from other jobs cannot be found fails here (it could never run) and
  // the next one is tried; each round fails one job, so this ends.
  while (job_id == 0) {
    int64_t candidate_id = 0;
    {  // finished before anything below writes
      A3D_ASSIGN_OR_RETURN(Statement query, db_->Prepare(next_job_sql));
      for (int i = 0; i < request.job_types_size(); ++i) query.Bind(i + 1, request.job_types(i));
      A3D_ASSIGN_OR_RETURN(const bool found, query.Step());
      if (!found) return response;
      candidate_id = query.ColumnInt64(0);
    }
    A3D_ASSIGN_OR_RETURN(const pb::Job candidate, LoadJob(candidate_id));
    inputs = std::map<std::string, pb::BlobRef>(candidate.inputs().begin(), candidate.inputs().end());
    const absl::Status resolved = ResolveJobInputs(candidate, /*required=*/true, &inputs);
    if (resolved.ok()) {
      job_id = candidate.id().value();
    } else if (absl::IsFailedPrecondition(resolved) || absl::IsInvalidArgument(resolved)) {
      A3D_RETURN_IF_ERROR(db_->Transaction([&] { return FailQueuedJob(candidate, std::string(resolved.message())); }));
      A3D_LOG_INFO("job {}: {}", candidate.id().value(), std::string(resolved.message()));
      NotifyJobChange();
    } else {
      return resolved;
    }
  }
  const std::string token = RandomHex(16);
  const int64_t expires = Now() + std::chrono::duration_cast<std::chrono::nanoseconds>(lease).count();
  A3D_ASSIGN_OR_RETURN(Statement update,
                       db_->Prepare("UPDATE jobs SET state = 2, attempts = attempts + 1, worker_id = ?, lease_token = ?, "
                                    "lease_expires_unix_ns = ?, progress_fraction = 0, progress_message = 'leased', "
                                    "inputs_json = ?, updated_unix_ns = ?, version = version + 1 WHERE id = ? AND state = 1"));
  update.Bind(1, request.worker_id()).Bind(2, token).Bind(3, expires).Bind(4, MapToJson(inputs, false)).Bind(5, Now())
      .Bind(6, job_id);
  A3D_RETURN_IF_ERROR(update.Run());
  NotifyJobChange();
  response.set_leased(true);
  A3D_ASSIGN_OR_RETURN(*response.mutable_job(), LoadJob(job_id));
  response.set_lease_token(token);
  response.set_lease_expires_unix_ns(expires);
  return response;
}

// The caller must hold the current, unexpired lease; anything else means another worker
// may have the job now, so this worker's work must be dropped.
static absl::Status RequireLease(const JobRow& row, const std::string& token, int64_t now) {
  const int64_t id = row.job.id().value();
  if (row.job.state() != pb::JOB_STATE_LEASED) {
    return absl::FailedPreconditionError(absl::StrCat("job ", id, " is ", pb::JobState_Name(row.job.state()),
                                                      ", not leased: the lease was lost; drop this work"));
  }
  if (row.lease_token != token) {
    return absl::FailedPreconditionError(absl::StrCat("job ", id, ": lease token is not current (the lease expired and "
                                                      "the job went to another worker); drop this work"));
  }
  if (row.lease_expires_unix_ns < now) {
    return absl::FailedPreconditionError(absl::StrCat("job ", id, ": the lease expired; drop this work"));
  }
  return absl::OkStatus();
}

absl::StatusOr<pb::HeartbeatResponse> ServiceImpl::Heartbeat(const Principal& principal, const pb::HeartbeatRequest& request) {
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kWorker, 0));
  if (!(request.progress_fraction() >= 0 && request.progress_fraction() <= 1)) {
    return absl::InvalidArgumentError(absl::StrCat("progress_fraction ", request.progress_fraction(), " is outside [0, 1]"));
  }
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(JobRow row, LoadJobRow(*db_, request.id().value()));
  A3D_RETURN_IF_ERROR(RequireLease(row, request.lease_token(), Now()));
  std::chrono::milliseconds lease = request.lease_duration_ms() > 0 ? std::chrono::milliseconds(request.lease_duration_ms())
                                                                    : options_.default_lease;
  lease = std::min(lease, options_.max_lease);
  const int64_t expires = Now() + std::chrono::duration_cast<std::chrono::nanoseconds>(lease).count();
  A3D_ASSIGN_OR_RETURN(Statement update,
                       db_->Prepare("UPDATE jobs SET progress_fraction = ?, progress_message = ?, lease_expires_unix_ns = ?, "
                                    "updated_unix_ns = ?, version = version + 1 WHERE id = ?"));
  update.Bind(1, request.progress_fraction()).Bind(2, request.progress_message()).Bind(3, expires).Bind(4, Now())
      .Bind(5, request.id().value());
  A3D_RETURN_IF_ERROR(update.Run());
  NotifyJobChange();
  pb::HeartbeatResponse response;
  response.set_lease_expires_unix_ns(expires);
  response.set_cancel_requested(row.job.cancel_requested());
  return response;
}

absl::StatusOr<pb::Job> ServiceImpl::CompleteJob(const Principal& principal, const pb::CompleteJobRequest& request) {
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kWorker, 0));
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(JobRow row, LoadJobRow(*db_, request.id().value()));
  A3D_RETURN_IF_ERROR(RequireLease(row, request.lease_token(), Now()));
  const pb::Job& job = row.job;
  const int64_t job_id = job.id().value();
  A3D_RETURN_IF_ERROR(db_->Transaction([&]() -> absl::Status {
    if (request.cancelled()) {
      A3D_RETURN_IF_ERROR(UpdateJobState(job_id, pb::JOB_STATE_CANCELLED, "cancelled while running"));
      A3D_RETURN_IF_ERROR(OnJobFailedFinally(job, "its ingest job was cancelled"));
      return FailDependents(job_id, "it was cancelled");
    }
    if (request.succeeded()) {
      for (const auto& [name, blob] : request.outputs()) {
        auto stored = RequireStudyBlob(blob.sha256(), job.study_id().value());
        if (!stored.ok()) return Annotate(stored.status(), absl::StrCat("job ", job_id, " output '", name, "'"));
      }
      A3D_ASSIGN_OR_RETURN(Statement update,
                           db_->Prepare("UPDATE jobs SET state = 3, outputs_json = ?, result_summary_json = ?, "
                                        "progress_fraction = 1, progress_message = 'done', lease_token = '', "
                                        "updated_unix_ns = ?, version = version + 1 WHERE id = ?"));
      pb::Job outputs;
      *outputs.mutable_outputs() = request.outputs();
      update.Bind(1, ToJson(outputs)).Bind(2, request.has_result_summary() ? ToJson(request.result_summary()) : "{}")
          .Bind(3, Now()).Bind(4, job_id);
      A3D_RETURN_IF_ERROR(update.Run());
      return OnJobSucceeded(job, request);
    }
    const std::string error = request.error().empty() ? "the worker reported a failure without a message" : request.error();
    if (request.retryable() && job.attempts() < job.max_attempts()) {
      return UpdateJobState(job_id, pb::JOB_STATE_QUEUED, error);
    }
    A3D_RETURN_IF_ERROR(UpdateJobState(job_id, pb::JOB_STATE_FAILED, error));
    A3D_RETURN_IF_ERROR(OnJobFailedFinally(job, error));
    return FailDependents(job_id, error);
  }));
  NotifyJobChange();
  return LoadJob(job_id);
}

// Results rows and the subject's state after a job succeeded (mu_ held, in a transaction).
absl::Status ServiceImpl::OnJobSucceeded(const pb::Job& job, const pb::CompleteJobRequest& request) {
  std::string summary_json = request.has_result_summary() ? ToJson(request.result_summary()) : "{}";
  // The "summary" output file holds the same summary with exact integers; the Struct in
  // the request carries numbers as doubles, which round nanosecond timestamps past 2^53.
  if (auto summary_blob = request.outputs().find("summary"); summary_blob != request.outputs().end()) {
    auto text = blobs_->ReadAll(summary_blob->second.sha256());
    if (text.ok() && nlohmann::json::accept(*text)) {
      const nlohmann::json parsed = nlohmann::json::parse(*text);
      if (parsed.is_object()) summary_json = parsed.dump();
    }
  }
  for (const auto& [name, blob] : request.outputs()) {
    A3D_ASSIGN_OR_RETURN(Statement insert,
                         db_->Prepare("INSERT INTO results (study_id, job_id, kind, subject_json, blob_sha256, summary_json, "
                                      "created_unix_ns) VALUES (?, ?, ?, ?, ?, ?, ?)"));
    insert.Bind(1, job.study_id().value()).Bind(2, job.id().value()).Bind(3, absl::StrCat(job.type(), ".", name))
        .Bind(4, ToJson(job.subject())).Bind(5, blob.sha256()).Bind(6, name == "summary" ? summary_json : "{}")
        .Bind(7, Now());
    A3D_RETURN_IF_ERROR(insert.Run());
  }
  if (job.type() == "build-model") return RecordModel(job, request);
  if (job.type() == "project-rois") return RecordModelRois(job, request);
  if (job.type() != "ingest") return absl::OkStatus();
  const char* table = job.subject().has_scan_id() ? "scans" : "recordings";
  const int64_t subject_id = job.subject().has_scan_id() ? job.subject().scan_id().value() : job.subject().recording_id().value();
  A3D_ASSIGN_OR_RETURN(Statement update,
                       db_->Prepare(absl::StrCat("UPDATE ", table, " SET state = ?, invalid_reason = '', summary_json = ? WHERE id = ?")));
  update.Bind(1, static_cast<int64_t>(pb::CAPTURE_STATE_READY)).Bind(2, summary_json).Bind(3, subject_id);
  return update.Run();
}

absl::StatusOr<std::optional<pb::BlobRef>> ServiceImpl::NewestModelFile(int64_t scan_id, const std::string& file) {
  A3D_ASSIGN_OR_RETURN(Statement query,
                       db_->Prepare("SELECT model_json FROM models WHERE scan_id = ? ORDER BY id DESC LIMIT 1"));
  query.Bind(1, scan_id);
  A3D_ASSIGN_OR_RETURN(const bool found, query.Step());
  if (!found) return std::optional<pb::BlobRef>();
  pb::Model model;
  A3D_RETURN_IF_ERROR(FromJson(query.ColumnText(0), &model, "model"));
  const auto it = model.files().find(file);
  if (it == model.files().end()) return std::optional<pb::BlobRef>();
  return std::optional<pb::BlobRef>(it->second);
}

// A finished build-model job registers the scan's model with its files ("model" folder tree,
// "trajectory", "summary"), so `a3d model list` and later jobs (localization) find it.
absl::Status ServiceImpl::RecordModel(const pb::Job& job, const pb::CompleteJobRequest& request) {
  if (!job.subject().has_scan_id()) return absl::OkStatus();
  pb::Model model;
  *model.mutable_study_id() = job.study_id();
  *model.mutable_scan_id() = job.subject().scan_id();
  *model.mutable_job_id() = job.id();
  for (const auto& [name, blob] : request.outputs()) (*model.mutable_files())[name] = blob;
  const int64_t now = Now();
  model.set_created_unix_ns(now);
  A3D_ASSIGN_OR_RETURN(Statement insert,
                       db_->Prepare("INSERT INTO models (study_id, scan_id, job_id, model_json, created_unix_ns) "
                                    "VALUES (?, ?, ?, ?, ?)"));
  insert.Bind(1, job.study_id().value()).Bind(2, job.subject().scan_id().value()).Bind(3, job.id().value())
      .Bind(4, ToJson(model)).Bind(5, now);
  return insert.Run();
}

absl::Status ServiceImpl::OnJobFailedFinally(const pb::Job& job, const std::string& error) {
  if (job.type() != "ingest") return absl::OkStatus();
  if (!job.subject().has_scan_id() && !job.subject().has_recording_id()) return absl::OkStatus();
  const char* table = job.subject().has_scan_id() ? "scans" : "recordings";
  const int64_t subject_id = job.subject().has_scan_id() ? job.subject().scan_id().value() : job.subject().recording_id().value();
  A3D_ASSIGN_OR_RETURN(Statement update,
                       db_->Prepare(absl::StrCat("UPDATE ", table, " SET state = ?, invalid_reason = ? WHERE id = ?")));
  update.Bind(1, static_cast<int64_t>(pb::CAPTURE_STATE_INVALID)).Bind(2, error).Bind(3, subject_id);
  return update.Run();
}

}  // namespace a3d::server

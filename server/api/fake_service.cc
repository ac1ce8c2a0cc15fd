#include "server/api/fake_service.h"

#include <algorithm>

#include "absl/strings/str_cat.h"

namespace a3d::server::testing {

namespace {

class StringBlobReader final : public BlobReader {
 public:
  StringBlobReader(std::string bytes, int64_t offset, int64_t total)
      : bytes_(std::move(bytes)), position_(offset), total_(total) {}
  int64_t size_bytes() const override { return total_; }
  absl::StatusOr<std::string> Read(int64_t max_bytes) override {
    const int64_t n = std::min<int64_t>(max_bytes, static_cast<int64_t>(bytes_.size()) - position_);
    if (n <= 0) return std::string();
    std::string out = bytes_.substr(static_cast<size_t>(position_), static_cast<size_t>(n));
    position_ += n;
    return out;
  }

 private:
  std::string bytes_;
  int64_t position_;
  int64_t total_;
};

// Acknowledges data messages in order; a gap is FAILED_PRECONDITION, as the real one.
class EchoCaptureSession final : public CaptureSession {
 public:
  absl::StatusOr<pb::CaptureResponse> Handle(const pb::CaptureRequest& request) override {
    pb::CaptureResponse response;
    response.set_session_id("s1");
    if (request.has_open()) {
      opened_ = true;
    } else if (!opened_) {
      return absl::FailedPreconditionError("capture stream: the first message must be open");
    } else if (request.seq() > committed_ + 1) {
      return absl::FailedPreconditionError(absl::StrCat(
          "capture session s1: message ", request.seq(), " after ", committed_, " leaves a gap"));
    } else if (request.seq() == committed_ + 1) {
      committed_ = request.seq();
    }
    if (request.has_finish()) {
      response.set_finished(true);
      response.mutable_recording_id()->set_value(5);
      response.mutable_ingest_job_id()->set_value(9);
    }
    response.set_committed_seq(committed_);
    return response;
  }

 private:
  bool opened_ = false;
  int64_t committed_ = 0;
};

}  // namespace

FakeService::FakeService() = default;

void FakeService::FailNext(const std::string& method, absl::Status status) {
  std::lock_guard<std::mutex> lock(mutex_);
  failures_[method] = std::move(status);
}

std::string FakeService::LastRequest(const std::string& method) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = last_request_.find(method);
  return it == last_request_.end() ? std::string() : it->second;
}

std::string FakeService::LastMethod() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return last_method_;
}

std::string FakeService::LastCaller() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return last_caller_;
}

int FakeService::Calls(const std::string& method) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = calls_.find(method);
  return it == calls_.end() ? 0 : it->second;
}

void FakeService::SetBlob(std::string sha256, std::string bytes, std::string media_type) {
  std::lock_guard<std::mutex> lock(mutex_);
  blob_.set_sha256(std::move(sha256));
  blob_.set_size_bytes(static_cast<int64_t>(bytes.size()));
  blob_.set_media_type(std::move(media_type));
  blob_bytes_ = std::move(bytes);
}

void FakeService::SetUpload(int64_t size_bytes) {
  std::lock_guard<std::mutex> lock(mutex_);
  upload_.Clear();
  upload_.set_upload_id("u1");
  upload_.mutable_study_id()->set_value(1);
  upload_.set_size_bytes(size_bytes);
  upload_.set_state(pb::UPLOAD_STATE_OPEN);
}

std::vector<std::pair<int64_t, std::string>> FakeService::AppendedChunks() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return chunks_;
}

void FakeService::SetJob(pb::Job job, std::vector<pb::Job> changes) {
  std::lock_guard<std::mutex> lock(mutex_);
  const int64_t id = job.id().value();
  jobs_[id] = std::move(job);
  job_changes_[id] = std::deque<pb::Job>(changes.begin(), changes.end());
}

bool FakeService::shut_down() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return shut_down_;
}

absl::Status FakeService::Enter(const std::string& method, const Principal& principal,
                                const google::protobuf::Message& request) {
  std::lock_guard<std::mutex> lock(mutex_);
  last_request_[method] = request.ShortDebugString();
  ++calls_[method];
  last_method_ = method;
  last_caller_ = principal.token_name;
  auto it = failures_.find(method);
  if (it == failures_.end()) return absl::OkStatus();
  absl::Status status = it->second;
  failures_.erase(it);
  return status;
}

#define A3D_FAKE_ENTER(method, principal, request) \
  if (absl::Status s = Enter(method, principal, request); !s.ok()) return s

absl::StatusOr<Principal> FakeService::Authenticate(std::string_view bearer_token) {
  Principal principal;
  if (bearer_token == kAdminToken) {
    principal.token_id = 1;
    principal.token_name = "admin";
    principal.role = pb::ROLE_ADMIN;
  } else if (bearer_token == kAnalystToken) {
    principal.token_id = 2;
    principal.token_name = "analyst";
    principal.role = pb::ROLE_ANALYST;
    principal.study_ids = {1};
  } else {
    return absl::UnauthenticatedError("unknown or revoked API token");
  }
  return principal;
}

absl::StatusOr<pb::CreateTokenResponse> FakeService::CreateToken(const Principal& p, const pb::CreateTokenRequest& r) {
  A3D_FAKE_ENTER("CreateToken", p, r);
  pb::CreateTokenResponse response;
  response.mutable_info()->mutable_id()->set_value(3);
  response.mutable_info()->set_name(r.name());
  response.mutable_info()->set_role(r.role());
  response.set_token("new-secret");
  return response;
}

absl::StatusOr<pb::ListTokensResponse> FakeService::ListTokens(const Principal& p, const pb::ListTokensRequest& r) {
  A3D_FAKE_ENTER("ListTokens", p, r);
  pb::ListTokensResponse response;
  response.add_tokens()->set_name("admin");
  return response;
}

absl::StatusOr<pb::TokenInfo> FakeService::RevokeToken(const Principal& p, const pb::RevokeTokenRequest& r) {
  A3D_FAKE_ENTER("RevokeToken", p, r);
  pb::TokenInfo info;
  *info.mutable_id() = r.id();
  info.set_revoked(true);
  return info;
}

absl::StatusOr<pb::TokenInfo> FakeService::WhoAmI(const Principal& p) {
  A3D_FAKE_ENTER("WhoAmI", p, pb::WhoAmIRequest());
  pb::TokenInfo info;
  info.mutable_id()->set_value(p.token_id);
  info.set_name(p.token_name);
  info.set_role(p.role);
  for (int64_t study : p.study_ids) info.add_study_ids()->set_value(study);
  return info;
}

absl::StatusOr<pb::Study> FakeService::CreateStudy(const Principal& p, const pb::CreateStudyRequest& r) {
  A3D_FAKE_ENTER("CreateStudy", p, r);
  std::lock_guard<std::mutex> lock(mutex_);
  pb::Study study;
  study.mutable_id()->set_value(static_cast<int64_t>(studies_.size()) + 1);
  study.set_name(r.name());
  study.set_description(r.description());
  study.set_created_unix_ns(1'700'000'000'000'000'000);
  studies_.push_back(study);
  return study;
}

// Analysts see study 1 only: anything else is PermissionDenied, as the real access rules.
absl::StatusOr<pb::Study> FakeService::GetStudy(const Principal& p, const pb::GetStudyRequest& r) {
  A3D_FAKE_ENTER("GetStudy", p, r);
  const int64_t id = r.id().value();
  if (p.role == pb::ROLE_ANALYST &&
      std::find(p.study_ids.begin(), p.study_ids.end(), id) == p.study_ids.end()) {
    return absl::PermissionDeniedError(absl::StrCat("token analyst may not read study ", id));
  }
  std::lock_guard<std::mutex> lock(mutex_);
  if (id < 1 || id > static_cast<int64_t>(studies_.size())) {
    return absl::NotFoundError(absl::StrCat("study ", id, " not found"));
  }
  return studies_[static_cast<size_t>(id - 1)];
}

absl::StatusOr<pb::ListStudiesResponse> FakeService::ListStudies(const Principal& p, const pb::ListStudiesRequest& r) {
  A3D_FAKE_ENTER("ListStudies", p, r);
  std::lock_guard<std::mutex> lock(mutex_);
  pb::ListStudiesResponse response;
  for (const pb::Study& study : studies_) *response.add_studies() = study;
  return response;
}

absl::StatusOr<pb::Participant> FakeService::CreateParticipant(const Principal& p, const pb::CreateParticipantRequest& r) {
  A3D_FAKE_ENTER("CreateParticipant", p, r);
  pb::Participant participant;
  participant.mutable_id()->set_value(4);
  *participant.mutable_study_id() = r.study_id();
  participant.set_label(r.label());
  return participant;
}

absl::StatusOr<pb::ListParticipantsResponse> FakeService::ListParticipants(const Principal& p, const pb::ListParticipantsRequest& r) {
  A3D_FAKE_ENTER("ListParticipants", p, r);
  pb::ListParticipantsResponse response;
  response.add_participants()->set_label("P01");
  return response;
}

absl::StatusOr<pb::Scan> FakeService::CreateScan(const Principal& p, const pb::CreateScanRequest& r) {
  A3D_FAKE_ENTER("CreateScan", p, r);
  pb::Scan scan;
  scan.mutable_id()->set_value(6);
  *scan.mutable_study_id() = r.study_id();
  scan.set_name(r.name());
  *scan.mutable_tree() = r.tree();
  scan.set_state(pb::CAPTURE_STATE_REGISTERED);
  return scan;
}

absl::StatusOr<pb::Scan> FakeService::GetScan(const Principal& p, const pb::GetScanRequest& r) {
  A3D_FAKE_ENTER("GetScan", p, r);
  pb::Scan scan;
  *scan.mutable_id() = r.id();
  return scan;
}

absl::StatusOr<pb::ListScansResponse> FakeService::ListScans(const Principal& p, const pb::ListScansRequest& r) {
  A3D_FAKE_ENTER("ListScans", p, r);
  pb::ListScansResponse response;
  response.add_scans()->set_name("shop");
  return response;
}

absl::StatusOr<pb::Recording> FakeService::CreateRecording(const Principal& p, const pb::CreateRecordingRequest& r) {
  A3D_FAKE_ENTER("CreateRecording", p, r);
  pb::Recording recording;
  recording.mutable_id()->set_value(7);
  *recording.mutable_study_id() = r.study_id();
  recording.set_name(r.name());
  return recording;
}

absl::StatusOr<pb::Recording> FakeService::GetRecording(const Principal& p, const pb::GetRecordingRequest& r) {
  A3D_FAKE_ENTER("GetRecording", p, r);
  pb::Recording recording;
  *recording.mutable_id() = r.id();
  return recording;
}

absl::StatusOr<pb::ListRecordingsResponse> FakeService::ListRecordings(const Principal& p, const pb::ListRecordingsRequest& r) {
  A3D_FAKE_ENTER("ListRecordings", p, r);
  pb::ListRecordingsResponse response;
  response.add_recordings()->set_name("walk");
  return response;
}

absl::StatusOr<pb::ListModelsResponse> FakeService::ListModels(const Principal& p, const pb::ListModelsRequest& r) {
  A3D_FAKE_ENTER("ListModels", p, r);
  return pb::ListModelsResponse();
}

absl::StatusOr<pb::RoiDefinitions> FakeService::SetRoiDefinitions(const Principal& p, const pb::SetRoiDefinitionsRequest& r) {
  A3D_FAKE_ENTER("SetRoiDefinitions", p, r);
  pb::RoiDefinitions response;
  *response.mutable_study_id() = r.study_id();
  return response;
}

absl::StatusOr<pb::RoiDefinitions> FakeService::GetRoiDefinitions(const Principal& p, const pb::GetRoiDefinitionsRequest& r) {
  A3D_FAKE_ENTER("GetRoiDefinitions", p, r);
  pb::RoiDefinitions response;
  *response.mutable_study_id() = r.study_id();
  return response;
}

absl::StatusOr<pb::Roi> FakeService::GetRoi(const Principal& p, const pb::GetRoiRequest& r) {
  A3D_FAKE_ENTER("GetRoi", p, r);
  pb::Roi response;
  *response.mutable_id() = r.roi_id();
  response.set_name("cereal_a");
  return response;
}

absl::StatusOr<pb::RoiDefinitions> FakeService::PutRoi(const Principal& p, const pb::PutRoiRequest& r) {
  A3D_FAKE_ENTER("PutRoi", p, r);
  pb::RoiDefinitions response;
  *response.mutable_study_id() = r.study_id();
  return response;
}

absl::StatusOr<pb::RoiDefinitions> FakeService::DeleteRoi(const Principal& p, const pb::DeleteRoiRequest& r) {
  A3D_FAKE_ENTER("DeleteRoi", p, r);
  pb::RoiDefinitions response;
  *response.mutable_study_id() = r.study_id();
  return response;
}

absl::StatusOr<pb::RoiDefinitions> FakeService::DeleteRoiDefinitions(const Principal& p, const pb::DeleteRoiDefinitionsRequest& r) {
  A3D_FAKE_ENTER("DeleteRoiDefinitions", p, r);
  pb::RoiDefinitions response;
  *response.mutable_study_id() = r.study_id();
  return response;
}

absl::StatusOr<pb::ModelRois> FakeService::ListModelRois(const Principal& p, const pb::ListModelRoisRequest& r) {
  A3D_FAKE_ENTER("ListModelRois", p, r);
  pb::ModelRois response;
  *response.mutable_model_id() = r.model_id();
  return response;
}

absl::StatusOr<pb::ModelRois> FakeService::ReplaceModelRois(const Principal& p, const pb::ReplaceModelRoisRequest& r) {
  A3D_FAKE_ENTER("ReplaceModelRois", p, r);
  pb::ModelRois response;
  *response.mutable_model_id() = r.model_id();
  return response;
}

absl::StatusOr<pb::ModelRois> FakeService::DeleteModelRoi(const Principal& p, const pb::DeleteModelRoiRequest& r) {
  A3D_FAKE_ENTER("DeleteModelRoi", p, r);
  pb::ModelRois response;
  *response.mutable_model_id() = r.model_id();
  return response;
}

absl::StatusOr<pb::ModelRois> FakeService::DeleteModelRois(const Principal& p, const pb::DeleteModelRoisRequest& r) {
  A3D_FAKE_ENTER("DeleteModelRois", p, r);
  pb::ModelRois response;
  *response.mutable_model_id() = r.model_id();
  return response;
}

absl::StatusOr<pb::ScanRoiPolygons> FakeService::SetScanRoiPolygons(const Principal& p, const pb::SetScanRoiPolygonsRequest& r) {
  A3D_FAKE_ENTER("SetScanRoiPolygons", p, r);
  pb::ScanRoiPolygons response;
  *response.mutable_scan_id() = r.scan_id();
  return response;
}

absl::StatusOr<pb::ScanRoiPolygons> FakeService::GetScanRoiPolygons(const Principal& p, const pb::GetScanRoiPolygonsRequest& r) {
  A3D_FAKE_ENTER("GetScanRoiPolygons", p, r);
  pb::ScanRoiPolygons response;
  *response.mutable_scan_id() = r.scan_id();
  return response;
}

absl::StatusOr<pb::ScanRoiPolygons> FakeService::DeleteScanRoiPolygons(const Principal& p, const pb::DeleteScanRoiPolygonsRequest& r) {
  A3D_FAKE_ENTER("DeleteScanRoiPolygons", p, r);
  pb::ScanRoiPolygons response;
  *response.mutable_scan_id() = r.scan_id();
  return response;
}

absl::StatusOr<pb::ModelRois> FakeService::SetModelManualRois(const Principal& p, const pb::SetModelManualRoisRequest& r) {
  A3D_FAKE_ENTER("SetModelManualRois", p, r);
  pb::ModelRois response;
  *response.mutable_model_id() = r.model_id();
  return response;
}

absl::StatusOr<pb::ModelRois> FakeService::DeleteModelManualRois(const Principal& p, const pb::DeleteModelManualRoisRequest& r) {
  A3D_FAKE_ENTER("DeleteModelManualRois", p, r);
  pb::ModelRois response;
  *response.mutable_model_id() = r.model_id();
  return response;
}

absl::StatusOr<pb::Upload> FakeService::CreateUpload(const Principal& p, const pb::CreateUploadRequest& r) {
  A3D_FAKE_ENTER("CreateUpload", p, r);
  std::lock_guard<std::mutex> lock(mutex_);
  upload_.Clear();
  upload_.set_upload_id("u1");
  *upload_.mutable_study_id() = r.study_id();
  upload_.set_size_bytes(r.size_bytes());
  upload_.set_sha256(r.sha256());
  upload_.set_media_type(r.media_type());
  upload_.set_state(pb::UPLOAD_STATE_OPEN);
  return upload_;
}

absl::StatusOr<pb::Upload> FakeService::GetUpload(const Principal& p, const pb::GetUploadRequest& r) {
  A3D_FAKE_ENTER("GetUpload", p, r);
  std::lock_guard<std::mutex> lock(mutex_);
  if (r.upload_id() != upload_.upload_id()) {
    return absl::NotFoundError(absl::StrCat("upload ", r.upload_id(), " not found"));
  }
  return upload_;
}

absl::StatusOr<pb::Upload> FakeService::AppendUpload(const Principal& p, const pb::UploadChunk& r) {
  A3D_FAKE_ENTER("AppendUpload", p, r);
  std::lock_guard<std::mutex> lock(mutex_);
  if (r.upload_id() != upload_.upload_id()) {
    return absl::NotFoundError(absl::StrCat("upload ", r.upload_id(), " not found"));
  }
  if (r.offset() != upload_.committed_bytes()) {
    return absl::FailedPreconditionError(absl::StrCat("upload u1: chunk at offset ", r.offset(),
                                                      " but committed_bytes is ",
                                                      upload_.committed_bytes()));
  }
  const int64_t end = r.offset() + static_cast<int64_t>(r.data().size());
  if (end > upload_.size_bytes()) {
    return absl::ResourceExhaustedError(absl::StrCat("upload u1: ", end, " bytes exceed the declared ",
                                                     upload_.size_bytes()));
  }
  chunks_.emplace_back(r.offset(), r.data());
  upload_.set_committed_bytes(end);
  if (end == upload_.size_bytes()) upload_.set_state(pb::UPLOAD_STATE_COMPLETE);
  return upload_;
}

absl::StatusOr<pb::BlobRef> FakeService::StatBlob(const Principal& p, const pb::StatBlobRequest& r) {
  A3D_FAKE_ENTER("StatBlob", p, r);
  std::lock_guard<std::mutex> lock(mutex_);
  if (r.sha256() != blob_.sha256()) return absl::NotFoundError(absl::StrCat("blob ", r.sha256(), " not found"));
  return blob_;
}

absl::StatusOr<std::unique_ptr<BlobReader>> FakeService::OpenBlob(const Principal& p, const pb::DownloadBlobRequest& r) {
  A3D_FAKE_ENTER("OpenBlob", p, r);
  std::lock_guard<std::mutex> lock(mutex_);
  if (r.sha256() != blob_.sha256()) return absl::NotFoundError(absl::StrCat("blob ", r.sha256(), " not found"));
  if (r.offset() > blob_.size_bytes()) return absl::OutOfRangeError("offset past the end of the blob");
  return std::unique_ptr<BlobReader>(
      std::make_unique<StringBlobReader>(blob_bytes_, r.offset(), blob_.size_bytes()));
}

absl::StatusOr<pb::Job> FakeService::SubmitJob(const Principal& p, const pb::SubmitJobRequest& r) {
  A3D_FAKE_ENTER("SubmitJob", p, r);
  pb::Job job;
  job.mutable_id()->set_value(11);
  job.set_type(r.type());
  *job.mutable_subject() = r.subject();
  job.set_state(pb::JOB_STATE_QUEUED);
  job.set_version(1);
  return job;
}

absl::StatusOr<pb::Job> FakeService::GetJob(const Principal& p, const pb::GetJobRequest& r) {
  A3D_FAKE_ENTER("GetJob", p, r);
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = jobs_.find(r.id().value());
  if (it == jobs_.end()) return absl::NotFoundError(absl::StrCat("job ", r.id().value(), " not found"));
  return it->second;
}

absl::StatusOr<pb::ListJobsResponse> FakeService::ListJobs(const Principal& p, const pb::ListJobsRequest& r) {
  A3D_FAKE_ENTER("ListJobs", p, r);
  std::lock_guard<std::mutex> lock(mutex_);
  pb::ListJobsResponse response;
  for (const auto& [id, job] : jobs_) *response.add_jobs() = job;
  return response;
}

absl::StatusOr<pb::Job> FakeService::WaitForJobChange(const Principal& p, const pb::JobId& id,
                                                      int64_t after_version,
                                                      std::chrono::milliseconds timeout) {
  A3D_FAKE_ENTER("WaitForJobChange", p, id);
  std::unique_lock<std::mutex> lock(mutex_);
  auto job = jobs_.find(id.value());
  if (job == jobs_.end()) return absl::NotFoundError(absl::StrCat("job ", id.value(), " not found"));
  std::deque<pb::Job>& changes = job_changes_[id.value()];
  if (changes.empty()) {
    // Nothing scripted: block like the real one, until shutdown or the timeout.
    changed_.wait_for(lock, timeout, [&] { return shut_down_; });
    return job->second;
  }
  job->second = changes.front();
  changes.pop_front();
  return job->second;
}

absl::StatusOr<pb::Job> FakeService::CancelJob(const Principal& p, const pb::CancelJobRequest& r) {
  A3D_FAKE_ENTER("CancelJob", p, r);
  pb::Job job;
  *job.mutable_id() = r.id();
  job.set_state(pb::JOB_STATE_CANCELLED);
  return job;
}

absl::StatusOr<pb::LeaseJobResponse> FakeService::LeaseJob(const Principal& p, const pb::LeaseJobRequest& r) {
  A3D_FAKE_ENTER("LeaseJob", p, r);
  pb::LeaseJobResponse response;
  response.set_leased(true);
  response.mutable_job()->mutable_id()->set_value(11);
  response.set_lease_token("lease-1");
  return response;
}

absl::StatusOr<pb::HeartbeatResponse> FakeService::Heartbeat(const Principal& p, const pb::HeartbeatRequest& r) {
  A3D_FAKE_ENTER("Heartbeat", p, r);
  pb::HeartbeatResponse response;
  response.set_lease_expires_unix_ns(42);
  return response;
}

absl::StatusOr<pb::Job> FakeService::CompleteJob(const Principal& p, const pb::CompleteJobRequest& r) {
  A3D_FAKE_ENTER("CompleteJob", p, r);
  pb::Job job;
  *job.mutable_id() = r.id();
  job.set_state(r.succeeded() ? pb::JOB_STATE_SUCCEEDED : pb::JOB_STATE_FAILED);
  return job;
}

absl::StatusOr<std::unique_ptr<CaptureSession>> FakeService::StartCapture(const Principal& p) {
  A3D_FAKE_ENTER("StartCapture", p, pb::CaptureOpen());
  return std::unique_ptr<CaptureSession>(std::make_unique<EchoCaptureSession>());
}

absl::StatusOr<pb::ListResultsResponse> FakeService::ListResults(const Principal& p, const pb::ListResultsRequest& r) {
  A3D_FAKE_ENTER("ListResults", p, r);
  pb::ListResultsResponse response;
  response.add_results()->set_kind("ingest_summary");
  return response;
}

absl::StatusOr<pb::GetAoiStatisticsResponse> FakeService::GetAoiStatistics(const Principal& p, const pb::GetAoiStatisticsRequest& r) {
  A3D_FAKE_ENTER("GetAoiStatistics", p, r);
  pb::GetAoiStatisticsResponse response;
  pb::AoiStatistic* row = response.add_statistics();
  row->set_roi("cereal_a");
  row->set_participant("P01");
  row->set_fixation_count(3);
  return response;
}

ServiceMetrics FakeService::Metrics() {
  ServiceMetrics metrics;
  metrics.jobs_by_state = {{"JOB_STATE_QUEUED", 2}, {"JOB_STATE_SUCCEEDED", 5}};
  metrics.blobs = 3;
  metrics.blob_bytes = 1234;
  return metrics;
}

void FakeService::Shutdown() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    shut_down_ = true;
  }
  changed_.notify_all();
}

#undef A3D_FAKE_ENTER

}  // namespace a3d::server::testing

#include "client/fake_a3d_server.h"

#include <algorithm>
#include <chrono>

#include "attention3d/v1/access.grpc.pb.h"
#include "attention3d/v1/analytics.grpc.pb.h"
#include "attention3d/v1/blobs.grpc.pb.h"
#include "attention3d/v1/jobs.grpc.pb.h"
#include "attention3d/v1/rois.grpc.pb.h"
#include "attention3d/v1/studies.grpc.pb.h"
#include "core/util/sha256.h"
#include "proto/rpc/blob_transfer.h"

#include <nlohmann/json.hpp>

namespace a3d::client::testing {

namespace {

using grpc::ServerContext;
using grpc::Status;
using grpc::StatusCode;

Status CheckToken(ServerContext* context) {
  const auto found = context->client_metadata().find("authorization");
  const std::string expected = std::string("Bearer ") + kFakeToken;
  if (found == context->client_metadata().end() ||
      std::string(found->second.data(), found->second.size()) != expected) {
    return Status(StatusCode::UNAUTHENTICATED, "missing or unknown API token");
  }
  return Status::OK;
}

#define FAKE_AUTHENTICATE(context)                   \
  do {                                               \
    const Status auth_status = CheckToken(context);  \
    if (!auth_status.ok()) return auth_status;       \
  } while (false)

int64_t NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
}

bool HasStudy(const FakeA3dState& state, int64_t id) {
  for (const pb::Study& study : state.studies) {
    if (study.id().value() == id) return true;
  }
  return false;
}

Status NoStudy(int64_t id) { return Status(StatusCode::NOT_FOUND, "study " + std::to_string(id) + " not found"); }

class Studies final : public pb::StudyService::Service {
 public:
  explicit Studies(std::shared_ptr<FakeA3dState> state) : state_(std::move(state)) {}

  Status CreateStudy(ServerContext* context, const pb::CreateStudyRequest* request, pb::Study* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    if (request->name().empty()) return Status(StatusCode::INVALID_ARGUMENT, "study name is empty");
    response->mutable_id()->set_value(static_cast<int64_t>(state_->studies.size()) + 1);
    response->set_name(request->name());
    response->set_description(request->description());
    response->set_created_unix_ns(NowNs());
    state_->studies.push_back(*response);
    return Status::OK;
  }
  Status GetStudy(ServerContext* context, const pb::GetStudyRequest* request, pb::Study* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    for (const pb::Study& study : state_->studies) {
      if (study.id().value() == request->id().value()) {
        *response = study;
        return Status::OK;
      }
    }
    return NoStudy(request->id().value());
  }
  Status ListStudies(ServerContext* context, const pb::ListStudiesRequest*, pb::ListStudiesResponse* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    for (const pb::Study& study : state_->studies) *response->add_studies() = study;
    return Status::OK;
  }
  Status CreateParticipant(ServerContext* context, const pb::CreateParticipantRequest* request,
                           pb::Participant* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    if (!HasStudy(*state_, request->study_id().value())) return NoStudy(request->study_id().value());
    response->mutable_id()->set_value(static_cast<int64_t>(state_->participants.size()) + 1);
    *response->mutable_study_id() = request->study_id();
    response->set_label(request->label());
    state_->participants.push_back(*response);
    return Status::OK;
  }
  Status ListParticipants(ServerContext* context, const pb::ListParticipantsRequest* request,
                          pb::ListParticipantsResponse* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    for (const pb::Participant& p : state_->participants) {
      if (p.study_id().value() == request->study_id().value()) *response->add_participants() = p;
    }
    return Status::OK;
  }
  Status CreateScan(ServerContext* context, const pb::CreateScanRequest* request, pb::Scan* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    if (!HasStudy(*state_, request->study_id().value())) return NoStudy(request->study_id().value());
    if (!state_->blobs.count(request->tree().sha256())) {
      return Status(StatusCode::FAILED_PRECONDITION, "tree blob " + request->tree().sha256() + " is not stored");
    }
    const int64_t id = static_cast<int64_t>(state_->scans.size()) + 1;
    response->mutable_id()->set_value(id);
    *response->mutable_study_id() = request->study_id();
    response->set_name(request->name());
    *response->mutable_tree() = request->tree();
    response->set_state(pb::CAPTURE_STATE_REGISTERED);
    response->mutable_ingest_job_id()->set_value(100 + id);
    state_->scans.push_back(*response);
    return Status::OK;
  }
  Status GetScan(ServerContext* context, const pb::GetScanRequest* request, pb::Scan* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    for (const pb::Scan& scan : state_->scans) {
      if (scan.id().value() == request->id().value()) {
        *response = scan;
        return Status::OK;
      }
    }
    return Status(StatusCode::NOT_FOUND, "scan " + std::to_string(request->id().value()) + " not found");
  }
  Status ListScans(ServerContext* context, const pb::ListScansRequest* request, pb::ListScansResponse* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    for (const pb::Scan& scan : state_->scans) {
      if (scan.study_id().value() == request->study_id().value()) *response->add_scans() = scan;
    }
    return Status::OK;
  }
  Status CreateRecording(ServerContext* context, const pb::CreateRecordingRequest* request,
                         pb::Recording* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    if (!HasStudy(*state_, request->study_id().value())) return NoStudy(request->study_id().value());
    if (!state_->blobs.count(request->tree().sha256())) {
      return Status(StatusCode::FAILED_PRECONDITION, "tree blob " + request->tree().sha256() + " is not stored");
    }
    const int64_t id = static_cast<int64_t>(state_->recordings.size()) + 1;
    response->mutable_id()->set_value(id);
    *response->mutable_study_id() = request->study_id();
    *response->mutable_participant_id() = request->participant_id();
    response->set_name(request->name());
    *response->mutable_tree() = request->tree();
    response->set_state(pb::CAPTURE_STATE_REGISTERED);
    response->mutable_ingest_job_id()->set_value(200 + id);
    state_->recordings.push_back(*response);
    return Status::OK;
  }

 private:
  std::shared_ptr<FakeA3dState> state_;
};

class Blobs final : public pb::BlobService::Service {
 public:
  explicit Blobs(std::shared_ptr<FakeA3dState> state) : state_(std::move(state)) {}

  Status CreateUpload(ServerContext* context, const pb::CreateUploadRequest* request, pb::Upload* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    if (!HasStudy(*state_, request->study_id().value())) return NoStudy(request->study_id().value());
    response->set_upload_id("u" + std::to_string(state_->uploads.size() + 1));
    *response->mutable_study_id() = request->study_id();
    response->set_size_bytes(request->size_bytes());
    response->set_sha256(request->sha256());
    response->set_media_type(request->media_type());
    response->set_state(pb::UPLOAD_STATE_OPEN);
    const auto stored = state_->blobs.find(request->sha256());
    if (stored != state_->blobs.end() && static_cast<int64_t>(stored->second.size()) == request->size_bytes()) {
      Complete(response);
    }
    state_->uploads[response->upload_id()] = *response;
    return Status::OK;
  }
  Status GetUpload(ServerContext* context, const pb::GetUploadRequest* request, pb::Upload* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    const auto found = state_->uploads.find(request->upload_id());
    if (found == state_->uploads.end()) return Status(StatusCode::NOT_FOUND, "upload " + request->upload_id());
    *response = found->second;
    return Status::OK;
  }
  Status UploadChunks(ServerContext* context, grpc::ServerReader<pb::UploadChunk>* reader, pb::Upload* response) override {
    FAKE_AUTHENTICATE(context);
    pb::UploadChunk chunk;
    std::string upload_id;
    while (reader->Read(&chunk)) {
      std::lock_guard lock(state_->mutex);
      const auto found = state_->uploads.find(chunk.upload_id());
      if (found == state_->uploads.end()) return Status(StatusCode::NOT_FOUND, "upload " + chunk.upload_id());
      pb::Upload& upload = found->second;
      upload_id = upload.upload_id();
      if (chunk.offset() != upload.committed_bytes()) {
        return Status(StatusCode::FAILED_PRECONDITION, "offset " + std::to_string(chunk.offset()) + " is not " +
                                                           std::to_string(upload.committed_bytes()));
      }
      std::string& data = state_->upload_data[upload_id];
      data += chunk.data();
      if (static_cast<int64_t>(data.size()) > upload.size_bytes()) return Status(StatusCode::INVALID_ARGUMENT, "too many bytes");
      upload.set_committed_bytes(static_cast<int64_t>(data.size()));
      if (upload.committed_bytes() == upload.size_bytes()) {
        if (Sha256Hex(data) != upload.sha256()) return Status(StatusCode::DATA_LOSS, "checksum mismatch");
        state_->blobs[upload.sha256()] = data;
        state_->media_types.emplace(upload.sha256(), upload.media_type());
        Complete(&upload);
      }
    }
    std::lock_guard lock(state_->mutex);
    *response = state_->uploads[upload_id];
    return Status::OK;
  }
  Status StatBlob(ServerContext* context, const pb::StatBlobRequest* request, pb::BlobRef* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    const auto found = state_->blobs.find(request->sha256());
    if (found == state_->blobs.end()) return Status(StatusCode::NOT_FOUND, "blob " + request->sha256() + " not found");
    response->set_sha256(found->first);
    response->set_size_bytes(static_cast<int64_t>(found->second.size()));
    response->set_media_type(state_->media_types[found->first]);
    return Status::OK;
  }
  Status DownloadBlob(ServerContext* context, const pb::DownloadBlobRequest* request,
                      grpc::ServerWriter<pb::BlobChunk>* writer) override {
    FAKE_AUTHENTICATE(context);
    std::string bytes;
    {
      std::lock_guard lock(state_->mutex);
      const auto found = state_->blobs.find(request->sha256());
      if (found == state_->blobs.end()) return Status(StatusCode::NOT_FOUND, "blob " + request->sha256() + " not found");
      bytes = found->second;
    }
    constexpr size_t kChunkBytes = 4096;
    for (size_t offset = static_cast<size_t>(request->offset()); offset < bytes.size(); offset += kChunkBytes) {
      pb::BlobChunk chunk;
      chunk.set_offset(static_cast<int64_t>(offset));
      chunk.set_data(bytes.substr(offset, kChunkBytes));
      if (!writer->Write(chunk)) break;
    }
    return Status::OK;
  }

 private:
  static void Complete(pb::Upload* upload) {
    upload->set_state(pb::UPLOAD_STATE_COMPLETE);
    upload->set_committed_bytes(upload->size_bytes());
    upload->mutable_blob()->set_sha256(upload->sha256());
    upload->mutable_blob()->set_size_bytes(upload->size_bytes());
    upload->mutable_blob()->set_media_type(upload->media_type());
  }

  std::shared_ptr<FakeA3dState> state_;
};

class Jobs final : public pb::JobService::Service {
 public:
  explicit Jobs(std::shared_ptr<FakeA3dState> state) : state_(std::move(state)) {}

  Status SubmitJob(ServerContext* context, const pb::SubmitJobRequest* request, pb::Job* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    state_->submitted.push_back(*request);
    response->mutable_id()->set_value(50 + static_cast<int64_t>(state_->submitted.size()));
    response->set_type(request->type());
    *response->mutable_subject() = request->subject();
    *response->mutable_depends_on() = request->depends_on();
    *response->mutable_parameters() = request->parameters();
    response->set_state(pb::JOB_STATE_QUEUED);
    return Status::OK;
  }
  Status GetJob(ServerContext* context, const pb::GetJobRequest* request, pb::Job* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    for (const pb::Job& job : state_->jobs) {
      if (job.id().value() == request->id().value()) {
        *response = job;
        return Status::OK;
      }
    }
    return Status(StatusCode::NOT_FOUND, "job " + std::to_string(request->id().value()) + " not found");
  }
  Status ListJobs(ServerContext* context, const pb::ListJobsRequest* request, pb::ListJobsResponse* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    for (const pb::Job& job : state_->jobs) {
      if (request->has_study_id() && job.study_id().value() != request->study_id().value()) continue;
      if (request->state() != pb::JOB_STATE_UNSPECIFIED && job.state() != request->state()) continue;
      *response->add_jobs() = job;
    }
    return Status::OK;
  }
  Status WatchJob(ServerContext* context, const pb::WatchJobRequest* request, grpc::ServerWriter<pb::Job>* writer) override {
    FAKE_AUTHENTICATE(context);
    std::vector<pb::Job> script;
    {
      std::lock_guard lock(state_->mutex);
      const auto found = state_->watch_scripts.find(request->id().value());
      if (found == state_->watch_scripts.end()) {
        return Status(StatusCode::NOT_FOUND, "job " + std::to_string(request->id().value()) + " not found");
      }
      script = found->second;
    }
    for (const pb::Job& job : script) {
      if (!writer->Write(job)) break;
    }
    return Status::OK;
  }

 private:
  std::shared_ptr<FakeA3dState> state_;
};

class Access final : public pb::AccessService::Service {
 public:
  explicit Access(std::shared_ptr<FakeA3dState> state) : state_(std::move(state)) {}

  Status WhoAmI(ServerContext* context, const pb::WhoAmIRequest*, pb::TokenInfo* response) override {
    FAKE_AUTHENTICATE(context);
    response->mutable_id()->set_value(1);
    response->set_name("bootstrap-admin");
    response->set_role(pb::ROLE_ADMIN);
    return Status::OK;
  }
  Status CreateToken(ServerContext* context, const pb::CreateTokenRequest* request,
                     pb::CreateTokenResponse* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    state_->token_requests.push_back(*request);
    response->mutable_info()->mutable_id()->set_value(1 + static_cast<int64_t>(state_->token_requests.size()));
    response->mutable_info()->set_name(request->name());
    response->mutable_info()->set_role(request->role());
    *response->mutable_info()->mutable_study_ids() = request->study_ids();
    response->set_token("a3d_generated_secret");
    return Status::OK;
  }

 private:
  std::shared_ptr<FakeA3dState> state_;
};

class Analytics final : public pb::AnalyticsService::Service {
 public:
  explicit Analytics(std::shared_ptr<FakeA3dState> state) : state_(std::move(state)) {}

  Status ListResults(ServerContext* context, const pb::ListResultsRequest* request,
                     pb::ListResultsResponse* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    if (!HasStudy(*state_, request->study_id().value())) return NoStudy(request->study_id().value());
    for (const pb::Result& result : state_->results) {
      if (result.study_id().value() == request->study_id().value()) *response->add_results() = result;
    }
    return Status::OK;
  }
  Status GetAoiStatistics(ServerContext* context, const pb::GetAoiStatisticsRequest* request,
                          pb::GetAoiStatisticsResponse* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    if (!HasStudy(*state_, request->study_id().value())) return NoStudy(request->study_id().value());
    *response->mutable_source_jobs() = state_->statistics.source_jobs();
    for (const pb::AoiStatistic& row : state_->statistics.statistics()) {
      if (!request->participant().empty() && row.participant() != request->participant()) continue;
      if (!request->roi().empty() && row.roi() != request->roi()) continue;
      *response->add_statistics() = row;
    }
    return Status::OK;
  }

 private:
  std::shared_ptr<FakeA3dState> state_;
};

class Rois final : public pb::RoiService::Service {
 public:
  explicit Rois(std::shared_ptr<FakeA3dState> state) : state_(std::move(state)) {}

  Status SetRoiDefinitions(ServerContext* context, const pb::SetRoiDefinitionsRequest* request,
                           pb::RoiDefinitions* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    const int64_t study = request->study_id().value();
    if (!HasStudy(*state_, study)) return NoStudy(study);
    auto tree = rpc::ParseTree(state_->blobs[request->folder().sha256()]);
    if (!tree.ok()) return Status(StatusCode::INVALID_ARGUMENT, std::string(tree.status().message()));
    std::map<std::string, pb::BlobRef> files;
    for (const pb::TreeEntry& entry : tree->entries()) files[entry.path()] = entry.blob();
    if (!files.count("roi_definitions.json")) return Status(StatusCode::INVALID_ARGUMENT, "no roi_definitions.json");
    const nlohmann::json json = nlohmann::json::parse(state_->blobs[files["roi_definitions.json"].sha256()], nullptr, false);
    if (json.is_discarded()) return Status(StatusCode::INVALID_ARGUMENT, "roi_definitions.json: not valid JSON");
    pb::RoiDefinitions definitions;
    definitions.mutable_study_id()->set_value(study);
    *definitions.mutable_folder() = request->folder();
    for (const nlohmann::json& entry : json["rois"]) {
      pb::Roi* roi = definitions.add_rois();
      roi->mutable_id()->set_value(entry["id"].get<int64_t>());
      roi->set_name(entry["name"].get<std::string>());
      for (const nlohmann::json& part : entry["parts"]) {
        pb::RoiPart* stored = roi->add_parts();
        stored->set_part(part["part"].get<int>());
        stored->set_image(part["image"].get<std::string>());
        *stored->mutable_blob() = files[stored->image()];
      }
    }
    state_->roi_definitions[study] = definitions;
    *response = definitions;
    return Status::OK;
  }
  Status GetRoiDefinitions(ServerContext* context, const pb::GetRoiDefinitionsRequest* request,
                           pb::RoiDefinitions* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    if (!HasStudy(*state_, request->study_id().value())) return NoStudy(request->study_id().value());
    *response = state_->roi_definitions[request->study_id().value()];
    *response->mutable_study_id() = request->study_id();
    return Status::OK;
  }
  Status DeleteRoi(ServerContext* context, const pb::DeleteRoiRequest* request, pb::RoiDefinitions* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    pb::RoiDefinitions& definitions = state_->roi_definitions[request->study_id().value()];
    pb::RoiDefinitions kept = definitions;
    kept.clear_rois();
    for (const pb::Roi& roi : definitions.rois()) {
      if (roi.id().value() != request->roi_id().value()) *kept.add_rois() = roi;
    }
    if (kept.rois_size() == definitions.rois_size()) {
      return Status(StatusCode::NOT_FOUND, "no ROI definition with id " + std::to_string(request->roi_id().value()));
    }
    definitions = kept;
    *response = kept;
    return Status::OK;
  }
  Status DeleteRoiDefinitions(ServerContext* context, const pb::DeleteRoiDefinitionsRequest* request,
                              pb::RoiDefinitions* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    state_->roi_definitions.erase(request->study_id().value());
    *response->mutable_study_id() = request->study_id();
    return Status::OK;
  }
  Status ListModelRois(ServerContext* context, const pb::ListModelRoisRequest* request, pb::ModelRois* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    const auto found = state_->model_rois.find(request->model_id().value());
    if (found == state_->model_rois.end()) return NoModel(request->model_id().value());
    *response = found->second;
    return Status::OK;
  }
  Status ReplaceModelRois(ServerContext* context, const pb::ReplaceModelRoisRequest* request,
                          pb::ModelRois* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    const auto found = state_->model_rois.find(request->model_id().value());
    if (found == state_->model_rois.end()) return NoModel(request->model_id().value());
    state_->last_replace = *request;
    found->second.set_source(pb::ROI_SOURCE_MANUAL);
    *response = found->second;
    return Status::OK;
  }
  Status DeleteModelRoi(ServerContext* context, const pb::DeleteModelRoiRequest* request, pb::ModelRois* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    const auto found = state_->model_rois.find(request->model_id().value());
    if (found == state_->model_rois.end()) return NoModel(request->model_id().value());
    pb::ModelRois kept = found->second;
    kept.clear_rois();
    for (const pb::ModelRoi& roi : found->second.rois()) {
      if (roi.id().value() != request->roi_id().value()) *kept.add_rois() = roi;
    }
    found->second = kept;
    *response = kept;
    return Status::OK;
  }
  Status DeleteModelRois(ServerContext* context, const pb::DeleteModelRoisRequest* request, pb::ModelRois* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    const auto found = state_->model_rois.find(request->model_id().value());
    if (found == state_->model_rois.end()) return NoModel(request->model_id().value());
    found->second.clear_rois();
    *response = found->second;
    return Status::OK;
  }
  Status SetModelManualRois(ServerContext* context, const pb::SetModelManualRoisRequest* request,
                            pb::ModelRois* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    const auto found = state_->model_rois.find(request->model_id().value());
    if (found == state_->model_rois.end()) return NoModel(request->model_id().value());
    *found->second.mutable_manual_rois3d() = request->rois3d();
    found->second.clear_manual_roi_ids();
    found->second.add_manual_roi_ids()->set_value(1);
    *response = found->second;
    return Status::OK;
  }
  Status DeleteModelManualRois(ServerContext* context, const pb::DeleteModelManualRoisRequest* request,
                               pb::ModelRois* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    const auto found = state_->model_rois.find(request->model_id().value());
    if (found == state_->model_rois.end()) return NoModel(request->model_id().value());
    found->second.clear_manual_rois3d();
    found->second.clear_manual_roi_ids();
    *response = found->second;
    return Status::OK;
  }
  Status SetScanRoiPolygons(ServerContext* context, const pb::SetScanRoiPolygonsRequest* request,
                            pb::ScanRoiPolygons* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    const std::string& csv = state_->blobs[request->csv().sha256()];
    pb::ScanRoiPolygons polygons;
    *polygons.mutable_scan_id() = request->scan_id();
    *polygons.mutable_csv() = request->csv();
    polygons.set_polygons(std::count(csv.begin(), csv.end(), '\n') - 1);
    state_->scan_polygons[request->scan_id().value()] = polygons;
    *response = polygons;
    return Status::OK;
  }
  Status GetScanRoiPolygons(ServerContext* context, const pb::GetScanRoiPolygonsRequest* request,
                            pb::ScanRoiPolygons* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    const auto found = state_->scan_polygons.find(request->scan_id().value());
    if (found == state_->scan_polygons.end()) return Status(StatusCode::NOT_FOUND, "no manual ROI polygons");
    *response = found->second;
    return Status::OK;
  }
  Status DeleteScanRoiPolygons(ServerContext* context, const pb::DeleteScanRoiPolygonsRequest* request,
                               pb::ScanRoiPolygons* response) override {
    FAKE_AUTHENTICATE(context);
    std::lock_guard lock(state_->mutex);
    const auto found = state_->scan_polygons.find(request->scan_id().value());
    if (found == state_->scan_polygons.end()) return Status(StatusCode::NOT_FOUND, "no manual ROI polygons");
    *response = found->second;
    state_->scan_polygons.erase(found);
    return Status::OK;
  }

 private:
  static Status NoModel(int64_t id) { return Status(StatusCode::NOT_FOUND, "model " + std::to_string(id) + " does not exist"); }
  std::shared_ptr<FakeA3dState> state_;
};

}  // namespace

pb::BlobRef FakeA3dState::AddBlob(const std::string& bytes, const std::string& media_type) {
  pb::BlobRef blob;
  blob.set_sha256(Sha256Hex(bytes));
  blob.set_size_bytes(static_cast<int64_t>(bytes.size()));
  blob.set_media_type(media_type);
  std::lock_guard lock(mutex);
  blobs[blob.sha256()] = bytes;
  media_types[blob.sha256()] = media_type;
  return blob;
}

FakeA3dServer::FakeA3dServer(std::shared_ptr<FakeA3dState> state) : state_(std::move(state)) {
  services_.push_back(std::make_unique<Studies>(state_));
  services_.push_back(std::make_unique<Blobs>(state_));
  services_.push_back(std::make_unique<Jobs>(state_));
  services_.push_back(std::make_unique<Access>(state_));
  services_.push_back(std::make_unique<Analytics>(state_));
  services_.push_back(std::make_unique<Rois>(state_));
  grpc::ServerBuilder builder;
  builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port_);
  for (const auto& service : services_) builder.RegisterService(service.get());
  server_ = builder.BuildAndStart();
}

FakeA3dServer::~FakeA3dServer() { Shutdown(); }

void FakeA3dServer::Shutdown() {
  if (server_) {
    server_->Shutdown(std::chrono::system_clock::now());
    server_.reset();
  }
}

}  // namespace a3d::client::testing

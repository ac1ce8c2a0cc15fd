#include "proto/rpc/fake_services.h"

#include <algorithm>

#include "core/util/sha256.h"

namespace a3d::testing {
namespace pb = ::attention3d::v1;

namespace {

grpc::Status CheckToken(const FakeState& state, grpc::ServerContext* context) {
  if (state.token.empty()) return grpc::Status::OK;
  const auto& metadata = context->client_metadata();
  const auto it = metadata.find("authorization");
  if (it == metadata.end() || std::string(it->second.data(), it->second.size()) != "Bearer " + state.token) {
    return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "missing or wrong token");
  }
  return grpc::Status::OK;
}

class FakeBlobService final : public pb::BlobService::Service {
 public:
  explicit FakeBlobService(std::shared_ptr<FakeState> state) : state_(std::move(state)) {}

  grpc::Status CreateUpload(grpc::ServerContext* context, const pb::CreateUploadRequest* request,
                            pb::Upload* response) override {
    std::lock_guard<std::mutex> lock(state_->mutex);
    if (auto status = CheckToken(*state_, context); !status.ok()) return status;
    if (!IsSha256Hex(request->sha256()) || request->size_bytes() < 0) {
      return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "bad sha256 or size");
    }
    pb::Upload upload;
    upload.set_upload_id("u" + std::to_string(state_->uploads.size() + 1));
    *upload.mutable_study_id() = request->study_id();
    upload.set_size_bytes(request->size_bytes());
    upload.set_sha256(request->sha256());
    upload.set_media_type(request->media_type());
    upload.set_state(pb::UPLOAD_STATE_OPEN);
    const auto existing = state_->blobs.find(request->sha256());
    if (existing != state_->blobs.end() && static_cast<int64_t>(existing->second.size()) == request->size_bytes()) {
      Complete(&upload);
    }
    state_->uploads[upload.upload_id()] = upload;
    *response = upload;
    state_->changed.notify_all();
    return grpc::Status::OK;
  }

  grpc::Status GetUpload(grpc::ServerContext* context, const pb::GetUploadRequest* request,
                         pb::Upload* response) override {
    std::lock_guard<std::mutex> lock(state_->mutex);
    if (auto status = CheckToken(*state_, context); !status.ok()) return status;
    const auto it = state_->uploads.find(request->upload_id());
    if (it == state_->uploads.end()) return grpc::Status(grpc::StatusCode::NOT_FOUND, "no such upload");
    *response = it->second;
    return grpc::Status::OK;
  }

  grpc::Status UploadChunks(grpc::ServerContext* context, grpc::ServerReader<pb::UploadChunk>* reader,
                            pb::Upload* response) override {
    {
      std::lock_guard<std::mutex> lock(state_->mutex);
      if (auto status = CheckToken(*state_, context); !status.ok()) return status;
      ++state_->upload_streams;
    }
    pb::UploadChunk chunk;
    int64_t stream_bytes = 0;
    std::string upload_id;
    while (reader->Read(&chunk)) {
      std::lock_guard<std::mutex> lock(state_->mutex);
      const auto it = state_->uploads.find(chunk.upload_id());
      if (it == state_->uploads.end()) return grpc::Status(grpc::StatusCode::NOT_FOUND, "no such upload");
      pb::Upload& upload = it->second;
      upload_id = upload.upload_id();
      if (upload.state() == pb::UPLOAD_STATE_COMPLETE) break;
      if (chunk.offset() != upload.committed_bytes()) {
        return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION, "offset is not committed_bytes");
      }
      if (upload.committed_bytes() + static_cast<int64_t>(chunk.data().size()) > upload.size_bytes()) {
        return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "data past the declared size");
      }
      state_->upload_data[upload_id] += chunk.data();
      upload.set_committed_bytes(upload.committed_bytes() + static_cast<int64_t>(chunk.data().size()));
      state_->upload_bytes_received += static_cast<int64_t>(chunk.data().size());
      stream_bytes += static_cast<int64_t>(chunk.data().size());
      if (upload.committed_bytes() == upload.size_bytes()) {
        if (Sha256Hex(state_->upload_data[upload_id]) != upload.sha256()) {
          upload.set_committed_bytes(0);
          state_->upload_data[upload_id].clear();
          return grpc::Status(grpc::StatusCode::DATA_LOSS, "checksum mismatch");
        }
        state_->blobs[upload.sha256()] = state_->upload_data[upload_id];
        Complete(&upload);
      } else if (state_->fail_upload_stream_after_bytes && stream_bytes >= *state_->fail_upload_stream_after_bytes) {
        state_->fail_upload_stream_after_bytes.reset();
        return grpc::Status(grpc::StatusCode::UNAVAILABLE, "injected: connection dropped");
      }
    }
    std::lock_guard<std::mutex> lock(state_->mutex);
    if (upload_id.empty()) return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "no chunks");
    *response = state_->uploads[upload_id];
    state_->changed.notify_all();
    return grpc::Status::OK;
  }

  grpc::Status StatBlob(grpc::ServerContext* context, const pb::StatBlobRequest* request,
                        pb::BlobRef* response) override {
    std::lock_guard<std::mutex> lock(state_->mutex);
    const auto it = state_->blobs.find(request->sha256());
    if (it == state_->blobs.end()) return grpc::Status(grpc::StatusCode::NOT_FOUND, "no such blob");
    response->set_sha256(it->first);
    response->set_size_bytes(static_cast<int64_t>(it->second.size()));
    return grpc::Status::OK;
  }

  grpc::Status DownloadBlob(grpc::ServerContext* context, const pb::DownloadBlobRequest* request,
                            grpc::ServerWriter<pb::BlobChunk>* writer) override {
    std::string bytes;
    int64_t chunk_bytes = 0;
    std::optional<int64_t> fail_after;
    {
      std::lock_guard<std::mutex> lock(state_->mutex);
      if (auto status = CheckToken(*state_, context); !status.ok()) return status;
      ++state_->download_streams;
      const auto it = state_->blobs.find(request->sha256());
      if (it == state_->blobs.end()) return grpc::Status(grpc::StatusCode::NOT_FOUND, "no such blob");
      bytes = it->second;
      chunk_bytes = state_->download_chunk_bytes;
      fail_after = state_->fail_download_stream_after_bytes;
      state_->fail_download_stream_after_bytes.reset();
    }
    int64_t sent = 0;
    for (int64_t offset = request->offset(); offset < static_cast<int64_t>(bytes.size()); offset += chunk_bytes) {
      if (fail_after && sent >= *fail_after) return grpc::Status(grpc::StatusCode::UNAVAILABLE, "injected: dropped");
      pb::BlobChunk chunk;
      chunk.set_offset(offset);
      chunk.set_data(bytes.substr(static_cast<size_t>(offset), static_cast<size_t>(chunk_bytes)));
      sent += static_cast<int64_t>(chunk.data().size());
      if (!writer->Write(chunk)) break;
    }
    return grpc::Status::OK;
  }

 private:
  void Complete(pb::Upload* upload) {
    upload->set_state(pb::UPLOAD_STATE_COMPLETE);
    upload->set_committed_bytes(upload->size_bytes());
    upload->mutable_blob()->set_sha256(upload->sha256());
    upload->mutable_blob()->set_size_bytes(upload->size_bytes());
    upload->mutable_blob()->set_media_type(upload->media_type());
  }

  std::shared_ptr<FakeState> state_;
};

class FakeWorkerService final : public pb::WorkerService::Service {
 public:
  explicit FakeWorkerService(std::shared_ptr<FakeState> state) : state_(std::move(state)) {}

  grpc::Status LeaseJob(grpc::ServerContext* context, const pb::LeaseJobRequest* request,
                        pb::LeaseJobResponse* response) override {
    std::lock_guard<std::mutex> lock(state_->mutex);
    if (auto status = CheckToken(*state_, context); !status.ok()) return status;
    ++state_->lease_requests;
    state_->changed.notify_all();
    for (pb::Job& job : state_->jobs) {
      const bool wanted = std::find(request->job_types().begin(), request->job_types().end(), job.type()) !=
                          request->job_types().end();
      if (job.state() != pb::JOB_STATE_QUEUED || !wanted) continue;
      job.set_state(pb::JOB_STATE_LEASED);
      job.set_attempts(job.attempts() + 1);
      job.set_worker_id(request->worker_id());
      const std::string token = "lease-" + std::to_string(++state_->leases_granted);
      state_->lease_tokens[job.id().value()] = token;
      response->set_leased(true);
      *response->mutable_job() = job;
      response->set_lease_token(token);
      state_->changed.notify_all();
      return grpc::Status::OK;
    }
    response->set_leased(false);
    return grpc::Status::OK;
  }

  grpc::Status Heartbeat(grpc::ServerContext* context, const pb::HeartbeatRequest* request,
                         pb::HeartbeatResponse* response) override {
    std::lock_guard<std::mutex> lock(state_->mutex);
    if (auto status = CheckToken(*state_, context); !status.ok()) return status;
    if (auto status = CheckLease(request->id().value(), request->lease_token()); !status.ok()) return status;
    state_->heartbeats.push_back(*request);
    pb::Job* job = state_->FindJob(request->id().value());
    job->set_progress_fraction(request->progress_fraction());
    job->set_progress_message(request->progress_message());
    response->set_cancel_requested(job->cancel_requested());
    grpc::Status status = grpc::Status::OK;
    if (state_->heartbeat_hook) status = state_->heartbeat_hook(*request, response);
    state_->changed.notify_all();
    return status;
  }

  grpc::Status CompleteJob(grpc::ServerContext* context, const pb::CompleteJobRequest* request,
                           pb::Job* response) override {
    std::lock_guard<std::mutex> lock(state_->mutex);
    if (auto status = CheckToken(*state_, context); !status.ok()) return status;
    if (auto status = CheckLease(request->id().value(), request->lease_token()); !status.ok()) return status;
    for (const auto& [name, blob] : request->outputs()) {
      if (!state_->blobs.count(blob.sha256())) {
        return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "output " + name + " was not uploaded");
      }
    }
    state_->completions.push_back(*request);
    state_->lease_tokens.erase(request->id().value());
    pb::Job* job = state_->FindJob(request->id().value());
    job->set_state(request->succeeded() ? pb::JOB_STATE_SUCCEEDED
                                        : (request->cancelled() ? pb::JOB_STATE_CANCELLED : pb::JOB_STATE_FAILED));
    if (!request->succeeded() && request->retryable() && job->attempts() < job->max_attempts()) {
      job->set_state(pb::JOB_STATE_QUEUED);
    }
    *job->mutable_outputs() = request->outputs();
    *job->mutable_result_summary() = request->result_summary();
    job->set_last_error(request->error());
    *response = *job;
    state_->changed.notify_all();
    return grpc::Status::OK;
  }

 private:
  grpc::Status CheckLease(int64_t job_id, const std::string& token) {
    const auto it = state_->lease_tokens.find(job_id);
    if (it == state_->lease_tokens.end() || it->second != token) {
      return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION, "lease expired or held by another worker");
    }
    return grpc::Status::OK;
  }

  std::shared_ptr<FakeState> state_;
};

}  // namespace

void FakeState::RevokeLease(int64_t job_id, bool requeue) {
  lease_tokens.erase(job_id);
  if (pb::Job* job = FindJob(job_id)) job->set_state(requeue ? pb::JOB_STATE_QUEUED : pb::JOB_STATE_FAILED);
  changed.notify_all();
}

pb::Job* FakeState::FindJob(int64_t job_id) {
  for (pb::Job& job : jobs) {
    if (job.id().value() == job_id) return &job;
  }
  return nullptr;
}

bool FakeState::WaitFor(const std::function<bool()>& done, std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(mutex);
  return changed.wait_for(lock, timeout, done);
}

FakeServer::FakeServer(std::shared_ptr<FakeState> state, int port)
    : state_(std::move(state)),
      blobs_(std::make_unique<FakeBlobService>(state_)),
      workers_(std::make_unique<FakeWorkerService>(state_)) {
  grpc::ServerBuilder builder;
  builder.AddListeningPort("127.0.0.1:" + std::to_string(port), grpc::InsecureServerCredentials(), &port_);
  builder.RegisterService(blobs_.get());
  builder.RegisterService(workers_.get());
  server_ = builder.BuildAndStart();
}

FakeServer::~FakeServer() { Shutdown(); }

void FakeServer::Shutdown() {
  if (server_) {
    server_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(2));
    server_->Wait();
    server_.reset();
  }
}

int64_t AddJob(FakeState& state, const std::string& type, const pb::BlobRef& tree, const std::string& subject,
               int64_t study_id) {
  std::lock_guard<std::mutex> lock(state.mutex);
  pb::Job job;
  job.mutable_id()->set_value(static_cast<int64_t>(state.jobs.size()) + 1);
  job.mutable_study_id()->set_value(study_id);
  job.set_type(type);
  if (subject == "scan") {
    job.mutable_subject()->mutable_scan_id()->set_value(1);
  } else {
    job.mutable_subject()->mutable_recording_id()->set_value(1);
  }
  (*job.mutable_inputs())["tree"] = tree;
  job.set_state(pb::JOB_STATE_QUEUED);
  job.set_max_attempts(3);
  state.jobs.push_back(job);
  state.changed.notify_all();
  return job.id().value();
}

}  // namespace a3d::testing

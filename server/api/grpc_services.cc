#include "server/api/grpc_services.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <limits>
#include <optional>
#include <string_view>

#include "absl/strings/str_cat.h"
#include "attention3d/v1/access.grpc.pb.h"
#include "attention3d/v1/analytics.grpc.pb.h"
#include "attention3d/v1/blobs.grpc.pb.h"
#include "attention3d/v1/capture.grpc.pb.h"
#include "attention3d/v1/jobs.grpc.pb.h"
#include "attention3d/v1/rois.grpc.pb.h"
#include "attention3d/v1/studies.grpc.pb.h"
#include "core/util/status.h"
#include "server/api/bearer_token.h"
#include "server/api/status_mapping.h"

namespace a3d::server {

namespace {

constexpr int64_t kDownloadChunkBytes = int64_t{1} << 20;
constexpr std::chrono::milliseconds kWatchWait{1000};

bool IsFinal(pb::JobState state) {
  return state == pb::JOB_STATE_SUCCEEDED || state == pb::JOB_STATE_FAILED ||
         state == pb::JOB_STATE_CANCELLED;
}

// What every RPC shares: authentication, the status mapping and the request counters.
class Core {
 public:
  Core(Service* service, RequestCounters* counters) : service_(service), counters_(counters) {}

  Service& service() { return *service_; }
  bool stopping() const { return stopping_.load(); }
  void BeginShutdown() { stopping_.store(true); }

  absl::StatusOr<Principal> Authenticate(const grpc::ServerContext& context) {
    const auto& metadata = context.client_metadata();
    const auto it = metadata.find("authorization");
    const bool present = it != metadata.end();
    const std::string_view header =
        present ? std::string_view(it->second.data(), it->second.size()) : std::string_view();
    absl::StatusOr<std::string> token = BearerToken(present, header);
    if (!token.ok()) return token.status();
    return service_->Authenticate(*token);
  }

  // Counts the call and maps its status: every RPC returns through here.
  grpc::Status Finish(std::string_view method, const absl::Status& status) {
    counters_->Add(method, ToStd(absl::StatusCodeToString(status.code())));
    return GrpcStatusFor(status);
  }

  // Authenticates, runs `call(principal)` and stores its result in `response`.
  template <typename Response, typename Call>
  grpc::Status Unary(grpc::ServerContext* context, std::string_view method, Response* response,
                     Call&& call) {
    absl::StatusOr<Principal> principal = Authenticate(*context);
    if (!principal.ok()) return Finish(method, principal.status());
    absl::StatusOr<Response> result = call(*principal);
    if (result.ok()) *response = *std::move(result);
    return Finish(method, result.status());
  }

 private:
  Service* service_;
  RequestCounters* counters_;
  std::atomic<bool> stopping_{false};
};

// One unary RPC: "Service/Rpc" for the counters, the request passed on unchanged.
#define A3D_GRPC_UNARY(ServiceName, Rpc, Request, Response)                                \
  grpc::Status Rpc(grpc::ServerContext* context, const pb::Request* request,               \
                   pb::Response* response) override {                                      \
    return core_.Unary(context, #ServiceName "/" #Rpc, response,                           \
                       [&](const Principal& p) { return core_.service().Rpc(p, *request); }); \
  }

class StudyGrpc final : public pb::StudyService::Service {
 public:
  explicit StudyGrpc(Core& core) : core_(core) {}
  A3D_GRPC_UNARY(StudyService, CreateStudy, CreateStudyRequest, Study)
  A3D_GRPC_UNARY(StudyService, GetStudy, GetStudyRequest, Study)
  A3D_GRPC_UNARY(StudyService, ListStudies, ListStudiesRequest, ListStudiesResponse)
  A3D_GRPC_UNARY(StudyService, CreateParticipant, CreateParticipantRequest, Participant)
  A3D_GRPC_UNARY(StudyService, ListParticipants, ListParticipantsRequest, ListParticipantsResponse)
  A3D_GRPC_UNARY(StudyService, CreateScan, CreateScanRequest, Scan)
  A3D_GRPC_UNARY(StudyService, GetScan, GetScanRequest, Scan)
  A3D_GRPC_UNARY(StudyService, ListScans, ListScansRequest, ListScansResponse)
  A3D_GRPC_UNARY(StudyService, CreateRecording, CreateRecordingRequest, Recording)
  A3D_GRPC_UNARY(StudyService, GetRecording, GetRecordingRequest, Recording)
  A3D_GRPC_UNARY(StudyService, ListRecordings, ListRecordingsRequest, ListRecordingsResponse)
  A3D_GRPC_UNARY(StudyService, ListModels, ListModelsRequest, ListModelsResponse)

 private:
  Core& core_;
};

class RoiGrpc final : public pb::RoiService::Service {
 public:
  explicit RoiGrpc(Core& core) : core_(core) {}
  A3D_GRPC_UNARY(RoiService, SetRoiDefinitions, SetRoiDefinitionsRequest, RoiDefinitions)
  A3D_GRPC_UNARY(RoiService, GetRoiDefinitions, GetRoiDefinitionsRequest, RoiDefinitions)
  A3D_GRPC_UNARY(RoiService, GetRoi, GetRoiRequest, Roi)
  A3D_GRPC_UNARY(RoiService, PutRoi, PutRoiRequest, RoiDefinitions)
  A3D_GRPC_UNARY(RoiService, DeleteRoi, DeleteRoiRequest, RoiDefinitions)
  A3D_GRPC_UNARY(RoiService, DeleteRoiDefinitions, DeleteRoiDefinitionsRequest, RoiDefinitions)
  A3D_GRPC_UNARY(RoiService, ListModelRois, ListModelRoisRequest, ModelRois)
  A3D_GRPC_UNARY(RoiService, ReplaceModelRois, ReplaceModelRoisRequest, ModelRois)
  A3D_GRPC_UNARY(RoiService, DeleteModelRoi, DeleteModelRoiRequest, ModelRois)
  A3D_GRPC_UNARY(RoiService, DeleteModelRois, DeleteModelRoisRequest, ModelRois)
  A3D_GRPC_UNARY(RoiService, SetModelManualRois, SetModelManualRoisRequest, ModelRois)
  A3D_GRPC_UNARY(RoiService, DeleteModelManualRois, DeleteModelManualRoisRequest, ModelRois)
  A3D_GRPC_UNARY(RoiService, SetScanRoiPolygons, SetScanRoiPolygonsRequest, ScanRoiPolygons)
  A3D_GRPC_UNARY(RoiService, GetScanRoiPolygons, GetScanRoiPolygonsRequest, ScanRoiPolygons)
  A3D_GRPC_UNARY(RoiService, DeleteScanRoiPolygons, DeleteScanRoiPolygonsRequest, ScanRoiPolygons)

 private:
  Core& core_;
};

class AccessGrpc final : public pb::AccessService::Service {
 public:
  explicit AccessGrpc(Core& core) : core_(core) {}
  A3D_GRPC_UNARY(AccessService, CreateToken, CreateTokenRequest, CreateTokenResponse)
  A3D_GRPC_UNARY(AccessService, ListTokens, ListTokensRequest, ListTokensResponse)
  A3D_GRPC_UNARY(AccessService, RevokeToken, RevokeTokenRequest, TokenInfo)

  grpc::Status WhoAmI(grpc::ServerContext* context, const pb::WhoAmIRequest*,
                      pb::TokenInfo* response) override {
    return core_.Unary(context, "AccessService/WhoAmI", response,
                       [&](const Principal& p) { return core_.service().WhoAmI(p); });
  }

 private:
  Core& core_;
};

class AnalyticsGrpc final : public pb::AnalyticsService::Service {
 public:
  explicit AnalyticsGrpc(Core& core) : core_(core) {}
  A3D_GRPC_UNARY(AnalyticsService, ListResults, ListResultsRequest, ListResultsResponse)
  A3D_GRPC_UNARY(AnalyticsService, GetAoiStatistics, GetAoiStatisticsRequest,
                 GetAoiStatisticsResponse)

 private:
  Core& core_;
};

class WorkerGrpc final : public pb::WorkerService::Service {
 public:
  explicit WorkerGrpc(Core& core) : core_(core) {}
  A3D_GRPC_UNARY(WorkerService, LeaseJob, LeaseJobRequest, LeaseJobResponse)
  A3D_GRPC_UNARY(WorkerService, Heartbeat, HeartbeatRequest, HeartbeatResponse)
  A3D_GRPC_UNARY(WorkerService, CompleteJob, CompleteJobRequest, Job)

 private:
  Core& core_;
};

class BlobGrpc final : public pb::BlobService::Service {
 public:
  explicit BlobGrpc(Core& core) : core_(core) {}
  A3D_GRPC_UNARY(BlobService, CreateUpload, CreateUploadRequest, Upload)
  A3D_GRPC_UNARY(BlobService, GetUpload, GetUploadRequest, Upload)
  A3D_GRPC_UNARY(BlobService, StatBlob, StatBlobRequest, BlobRef)

  // Each chunk is one AppendUpload; the answer is the upload after the last one.
  grpc::Status UploadChunks(grpc::ServerContext* context, grpc::ServerReader<pb::UploadChunk>* reader,
                            pb::Upload* response) override {
    constexpr std::string_view kMethod = "BlobService/UploadChunks";
    absl::StatusOr<Principal> principal = core_.Authenticate(*context);
    if (!principal.ok()) return core_.Finish(kMethod, principal.status());
    pb::UploadChunk chunk;
    std::optional<pb::Upload> last;
    while (reader->Read(&chunk)) {
      absl::StatusOr<pb::Upload> upload = core_.service().AppendUpload(*principal, chunk);
      if (!upload.ok()) return core_.Finish(kMethod, upload.status());
      last = *std::move(upload);
    }
    if (!last) {
      return core_.Finish(kMethod, absl::InvalidArgumentError(
                                       "UploadChunks: the stream ended without a chunk"));
    }
    *response = *std::move(last);
    return core_.Finish(kMethod, absl::OkStatus());
  }

  // Streams [offset, offset + length) (length 0: to the end) in chunks of 1 MiB.
  grpc::Status DownloadBlob(grpc::ServerContext* context, const pb::DownloadBlobRequest* request,
                            grpc::ServerWriter<pb::BlobChunk>* writer) override {
    constexpr std::string_view kMethod = "BlobService/DownloadBlob";
    absl::StatusOr<Principal> principal = core_.Authenticate(*context);
    if (!principal.ok()) return core_.Finish(kMethod, principal.status());
    if (request->offset() < 0 || request->length() < 0) {
      return core_.Finish(kMethod, absl::InvalidArgumentError(absl::StrCat(
                                       "DownloadBlob ", ToAbsl(request->sha256()), ": offset ",
                                       request->offset(), " and length ", request->length(),
                                       " must not be negative")));
    }
    absl::StatusOr<std::unique_ptr<BlobReader>> blob =
        core_.service().OpenBlob(*principal, *request);
    if (!blob.ok()) return core_.Finish(kMethod, blob.status());
    return core_.Finish(kMethod, Send(**blob, *request, *context, *writer));
  }

 private:
  static absl::Status Send(BlobReader& blob, const pb::DownloadBlobRequest& request,
                           grpc::ServerContext& context, grpc::ServerWriter<pb::BlobChunk>& writer) {
    int64_t remaining =
        request.length() > 0 ? request.length() : std::numeric_limits<int64_t>::max();
    pb::BlobChunk chunk;
    chunk.set_offset(request.offset());
    while (remaining > 0) {
      if (context.IsCancelled()) return absl::CancelledError("DownloadBlob: client cancelled");
      absl::StatusOr<std::string> data = blob.Read(std::min(kDownloadChunkBytes, remaining));
      if (!data.ok()) return data.status();
      if (data->empty()) break;
      const auto size = static_cast<int64_t>(data->size());
      chunk.set_data(*std::move(data));
      if (!writer.Write(chunk)) return absl::CancelledError("DownloadBlob: client went away");
      chunk.set_offset(chunk.offset() + size);
      remaining -= size;
    }
    return absl::OkStatus();
  }

  Core& core_;
};

class JobGrpc final : public pb::JobService::Service {
 public:
  explicit JobGrpc(Core& core) : core_(core) {}
  A3D_GRPC_UNARY(JobService, SubmitJob, SubmitJobRequest, Job)
  A3D_GRPC_UNARY(JobService, GetJob, GetJobRequest, Job)
  A3D_GRPC_UNARY(JobService, ListJobs, ListJobsRequest, ListJobsResponse)
  A3D_GRPC_UNARY(JobService, CancelJob, CancelJobRequest, Job)

  // The job now, then every change, until a final state, the client cancels, or the server
  // shuts down (UNAVAILABLE: watch again after the restart).
  grpc::Status WatchJob(grpc::ServerContext* context, const pb::WatchJobRequest* request,
                        grpc::ServerWriter<pb::Job>* writer) override {
    constexpr std::string_view kMethod = "JobService/WatchJob";
    absl::StatusOr<Principal> principal = core_.Authenticate(*context);
    if (!principal.ok()) return core_.Finish(kMethod, principal.status());
    return core_.Finish(kMethod, Watch(*principal, request->id(), *context, *writer));
  }

 private:
  absl::Status Watch(const Principal& principal, const pb::JobId& id,
                     grpc::ServerContext& context, grpc::ServerWriter<pb::Job>& writer) {
    pb::GetJobRequest get;
    *get.mutable_id() = id;
    absl::StatusOr<pb::Job> job = core_.service().GetJob(principal, get);
    if (!job.ok()) return job.status();
    if (!writer.Write(*job)) return absl::CancelledError("WatchJob: client went away");
    while (!IsFinal(job->state())) {
      if (context.IsCancelled()) return absl::CancelledError("WatchJob: client cancelled");
      if (core_.stopping()) {
        return absl::UnavailableError("a3d-server is shutting down; watch the job again later");
      }
      absl::StatusOr<pb::Job> next =
          core_.service().WaitForJobChange(principal, id, job->version(), kWatchWait);
      if (!next.ok()) return next.status();
      if (next->version() <= job->version()) continue;  // the wait timed out
      job = *std::move(next);
      if (!writer.Write(*job)) return absl::CancelledError("WatchJob: client went away");
    }
    return absl::OkStatus();
  }

  Core& core_;
};

class CaptureGrpc final : public pb::CaptureService::Service {
 public:
  explicit CaptureGrpc(Core& core) : core_(core) {}

  // One capture session per stream: every request is answered with session->Handle's
  // response; its first error ends the stream with that status.
  grpc::Status Stream(grpc::ServerContext* context,
                      grpc::ServerReaderWriter<pb::CaptureResponse, pb::CaptureRequest>* stream) override {
    constexpr std::string_view kMethod = "CaptureService/Stream";
    absl::StatusOr<Principal> principal = core_.Authenticate(*context);
    if (!principal.ok()) return core_.Finish(kMethod, principal.status());
    absl::StatusOr<std::unique_ptr<CaptureSession>> session =
        core_.service().StartCapture(*principal);
    if (!session.ok()) return core_.Finish(kMethod, session.status());
    pb::CaptureRequest request;
    while (stream->Read(&request)) {
      absl::StatusOr<pb::CaptureResponse> response = (*session)->Handle(request);
      if (!response.ok()) return core_.Finish(kMethod, response.status());
      if (!stream->Write(*response)) {
        return core_.Finish(kMethod, absl::CancelledError("CaptureService/Stream: agent went away"));
      }
    }
    return core_.Finish(kMethod, absl::OkStatus());
  }

 private:
  Core& core_;
};

#undef A3D_GRPC_UNARY

}  // namespace

struct GrpcFrontEnd::Impl {
  Impl(Service* service, RequestCounters* counters)
      : core(service, counters),
        studies(core),
        blobs(core),
        jobs(core),
        workers(core),
        capture(core),
        access(core),
        analytics(core),
        rois(core) {}
  Core core;
  StudyGrpc studies;
  BlobGrpc blobs;
  JobGrpc jobs;
  WorkerGrpc workers;
  CaptureGrpc capture;
  AccessGrpc access;
  AnalyticsGrpc analytics;
  RoiGrpc rois;
};

GrpcFrontEnd::GrpcFrontEnd(Service* service, RequestCounters* counters)
    : impl_(std::make_unique<Impl>(service, counters)) {}

GrpcFrontEnd::~GrpcFrontEnd() = default;

void GrpcFrontEnd::RegisterWith(grpc::ServerBuilder* builder) {
  builder->RegisterService(&impl_->studies);
  builder->RegisterService(&impl_->blobs);
  builder->RegisterService(&impl_->jobs);
  builder->RegisterService(&impl_->workers);
  builder->RegisterService(&impl_->capture);
  builder->RegisterService(&impl_->access);
  builder->RegisterService(&impl_->analytics);
  builder->RegisterService(&impl_->rois);
}

void GrpcFrontEnd::BeginShutdown() { impl_->core.BeginShutdown(); }

}  // namespace a3d::server

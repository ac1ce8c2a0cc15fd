#pragma once
// The one service layer of a3d-server. The gRPC and the REST front ends both translate their
// requests into these calls and the returned absl::Status into their own codes
// (server/api/status_mapping.h), so behaviour, validation and access control live here once.
//
// Every call takes the authenticated caller first. Methods are thread-safe; the state lives
// in SQLite (server/store) and the blob store, so a restarted server continues where it
// stopped.

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "attention3d/v1/access.pb.h"
#include "attention3d/v1/analytics.pb.h"
#include "attention3d/v1/blobs.pb.h"
#include "attention3d/v1/capture.pb.h"
#include "attention3d/v1/jobs.pb.h"
#include "attention3d/v1/rois.pb.h"
#include "attention3d/v1/studies.pb.h"

namespace a3d::server {

namespace pb = ::attention3d::v1;

// Who is calling, from the bearer token. Study scope is empty for "every study".
struct Principal {
  int64_t token_id = 0;
  std::string token_name;
  pb::Role role = pb::ROLE_UNSPECIFIED;
  std::vector<int64_t> study_ids;
};

struct ServiceOptions {
  std::filesystem::path data_dir;          // SQLite file, blobs/, uploads/, captures/
  int64_t max_upload_bytes = int64_t{8} << 30;   // per blob; larger declared sizes are refused
  int64_t max_chunk_bytes = int64_t{4} << 20;    // per UploadChunk / capture message payload
  std::chrono::milliseconds default_lease{30'000};
  std::chrono::milliseconds max_lease{600'000};
  int default_max_attempts = 3;
  // The clock, for lease expiry; tests may inject one.
  std::function<int64_t()> now_unix_ns;
};

// Counters the metrics endpoint prints (Prometheus text format).
struct ServiceMetrics {
  std::vector<std::pair<std::string, int64_t>> jobs_by_state;  // state name -> count
  int64_t blobs = 0;
  int64_t blob_bytes = 0;
  int64_t uploads_open = 0;
  int64_t uploaded_bytes_total = 0;    // since start
  int64_t capture_sessions_open = 0;
};

// Reads a blob in chunks (downloads stream from it).
class BlobReader {
 public:
  virtual ~BlobReader() = default;
  virtual int64_t size_bytes() const = 0;
  // Reads up to `max_bytes` at the current position; an empty result is the end. A read
  // that finds the stored bytes no longer match their SHA-256 at the end returns DataLoss.
  virtual absl::StatusOr<std::string> Read(int64_t max_bytes) = 0;
};

// One capture agent connection's view of a capture session.
class CaptureSession {
 public:
  virtual ~CaptureSession() = default;
  // The response to send after `request` (open, data or finish); duplicates (seq at or
  // below committed) are acknowledged without being stored again.
  virtual absl::StatusOr<pb::CaptureResponse> Handle(const pb::CaptureRequest& request) = 0;
};

class Service {
 public:
  // Opens (creating and migrating) the database under options.data_dir. On the first start
  // of an empty data dir it creates an admin token, written to `bootstrap_admin_token`.
  static absl::StatusOr<std::unique_ptr<Service>> Open(ServiceOptions options,
                                                       std::string* bootstrap_admin_token);
  virtual ~Service() = default;

  // ------------------------------------------------------------------ access
  // Unauthenticated for an unknown or revoked token.
  virtual absl::StatusOr<Principal> Authenticate(std::string_view bearer_token) = 0;
  virtual absl::StatusOr<pb::CreateTokenResponse> CreateToken(const Principal&, const pb::CreateTokenRequest&) = 0;
  virtual absl::StatusOr<pb::ListTokensResponse> ListTokens(const Principal&, const pb::ListTokensRequest&) = 0;
  virtual absl::StatusOr<pb::TokenInfo> RevokeToken(const Principal&, const pb::RevokeTokenRequest&) = 0;
  virtual absl::StatusOr<pb::TokenInfo> WhoAmI(const Principal&) = 0;

  // ------------------------------------------------------------------ studies
  virtual absl::StatusOr<pb::Study> CreateStudy(const Principal&, const pb::CreateStudyRequest&) = 0;
  virtual absl::StatusOr<pb::Study> GetStudy(const Principal&, const pb::GetStudyRequest&) = 0;
  virtual absl::StatusOr<pb::ListStudiesResponse> ListStudies(const Principal&, const pb::ListStudiesRequest&) = 0;
  virtual absl::StatusOr<pb::Participant> CreateParticipant(const Principal&, const pb::CreateParticipantRequest&) = 0;
  virtual absl::StatusOr<pb::ListParticipantsResponse> ListParticipants(const Principal&, const pb::ListParticipantsRequest&) = 0;
  virtual absl::StatusOr<pb::Scan> CreateScan(const Principal&, const pb::CreateScanRequest&) = 0;
  virtual absl::StatusOr<pb::Scan> GetScan(const Principal&, const pb::GetScanRequest&) = 0;
  virtual absl::StatusOr<pb::ListScansResponse> ListScans(const Principal&, const pb::ListScansRequest&) = 0;
  virtual absl::StatusOr<pb::Recording> CreateRecording(const Principal&, const pb::CreateRecordingRequest&) = 0;
  virtual absl::StatusOr<pb::Recording> GetRecording(const Principal&, const pb::GetRecordingRequest&) = 0;
  virtual absl::StatusOr<pb::ListRecordingsResponse> ListRecordings(const Principal&, const pb::ListRecordingsRequest&) = 0;
  virtual absl::StatusOr<pb::ListModelsResponse> ListModels(const Principal&, const pb::ListModelsRequest&) = 0;

  // ------------------------------------------------------------------ ROIs (rois.cc, docs/rois.md)
  // The study's ROI definitions: replaced all at once from an uploaded folder, or one ROI at
  // a time. Every change validates the whole set (ids, names, parts, decodable images) and
  // writes the folder the jobs get as input "definitions".
  virtual absl::StatusOr<pb::RoiDefinitions> SetRoiDefinitions(const Principal&, const pb::SetRoiDefinitionsRequest&) = 0;
  virtual absl::StatusOr<pb::RoiDefinitions> GetRoiDefinitions(const Principal&, const pb::GetRoiDefinitionsRequest&) = 0;
  virtual absl::StatusOr<pb::Roi> GetRoi(const Principal&, const pb::GetRoiRequest&) = 0;
  virtual absl::StatusOr<pb::RoiDefinitions> PutRoi(const Principal&, const pb::PutRoiRequest&) = 0;
  virtual absl::StatusOr<pb::RoiDefinitions> DeleteRoi(const Principal&, const pb::DeleteRoiRequest&) = 0;
  virtual absl::StatusOr<pb::RoiDefinitions> DeleteRoiDefinitions(const Principal&, const pb::DeleteRoiDefinitionsRequest&) = 0;
  // The 3D ROIs of a model: recorded from a succeeded project-rois job, or uploaded.
  virtual absl::StatusOr<pb::ModelRois> ListModelRois(const Principal&, const pb::ListModelRoisRequest&) = 0;
  virtual absl::StatusOr<pb::ModelRois> ReplaceModelRois(const Principal&, const pb::ReplaceModelRoisRequest&) = 0;
  virtual absl::StatusOr<pb::ModelRois> DeleteModelRoi(const Principal&, const pb::DeleteModelRoiRequest&) = 0;
  virtual absl::StatusOr<pb::ModelRois> DeleteModelRois(const Principal&, const pb::DeleteModelRoisRequest&) = 0;
  virtual absl::StatusOr<pb::ModelRois> SetModelManualRois(const Principal&, const pb::SetModelManualRoisRequest&) = 0;
  virtual absl::StatusOr<pb::ModelRois> DeleteModelManualRois(const Principal&, const pb::DeleteModelManualRoisRequest&) = 0;
  // Manual 2D polygons of a scan (project-rois' input with polygon_source=manual).
  virtual absl::StatusOr<pb::ScanRoiPolygons> SetScanRoiPolygons(const Principal&, const pb::SetScanRoiPolygonsRequest&) = 0;
  virtual absl::StatusOr<pb::ScanRoiPolygons> GetScanRoiPolygons(const Principal&, const pb::GetScanRoiPolygonsRequest&) = 0;
  virtual absl::StatusOr<pb::ScanRoiPolygons> DeleteScanRoiPolygons(const Principal&, const pb::DeleteScanRoiPolygonsRequest&) = 0;

  // ------------------------------------------------------------------ blobs
  virtual absl::StatusOr<pb::Upload> CreateUpload(const Principal&, const pb::CreateUploadRequest&) = 0;
  virtual absl::StatusOr<pb::Upload> GetUpload(const Principal&, const pb::GetUploadRequest&) = 0;
  // Appends one chunk (offset must equal committed_bytes); the chunk that completes the
  // declared size verifies the SHA-256 and publishes the blob atomically.
  virtual absl::StatusOr<pb::Upload> AppendUpload(const Principal&, const pb::UploadChunk&) = 0;
  virtual absl::StatusOr<pb::BlobRef> StatBlob(const Principal&, const pb::StatBlobRequest&) = 0;
  virtual absl::StatusOr<std::unique_ptr<BlobReader>> OpenBlob(const Principal&, const pb::DownloadBlobRequest&) = 0;

  // ------------------------------------------------------------------ jobs
  virtual absl::StatusOr<pb::Job> SubmitJob(const Principal&, const pb::SubmitJobRequest&) = 0;
  virtual absl::StatusOr<pb::Job> GetJob(const Principal&, const pb::GetJobRequest&) = 0;
  virtual absl::StatusOr<pb::ListJobsResponse> ListJobs(const Principal&, const pb::ListJobsRequest&) = 0;
  // Blocks until the job's version exceeds `after_version` or `timeout` passes (then returns
  // the job unchanged). WatchJob streams by calling this in a loop.
  virtual absl::StatusOr<pb::Job> WaitForJobChange(const Principal&, const pb::JobId& id,
                                                   int64_t after_version,
                                                   std::chrono::milliseconds timeout) = 0;
  virtual absl::StatusOr<pb::Job> CancelJob(const Principal&, const pb::CancelJobRequest&) = 0;
  virtual absl::StatusOr<pb::LeaseJobResponse> LeaseJob(const Principal&, const pb::LeaseJobRequest&) = 0;
  virtual absl::StatusOr<pb::HeartbeatResponse> Heartbeat(const Principal&, const pb::HeartbeatRequest&) = 0;
  virtual absl::StatusOr<pb::Job> CompleteJob(const Principal&, const pb::CompleteJobRequest&) = 0;

  // ------------------------------------------------------------------ capture
  // One per agent stream; the first request must be `open`.
  virtual absl::StatusOr<std::unique_ptr<CaptureSession>> StartCapture(const Principal&) = 0;

  // ------------------------------------------------------------------ results
  virtual absl::StatusOr<pb::ListResultsResponse> ListResults(const Principal&, const pb::ListResultsRequest&) = 0;
  virtual absl::StatusOr<pb::GetAoiStatisticsResponse> GetAoiStatistics(const Principal&, const pb::GetAoiStatisticsRequest&) = 0;

  // ------------------------------------------------------------------ operations
  virtual ServiceMetrics Metrics() = 0;
  // Wakes every blocked WaitForJobChange (server shutdown).
  virtual void Shutdown() = 0;
};

}  // namespace a3d::server

#pragma once
// An in-memory Service for the front-end tests: two tokens, studies kept in a vector, one
// upload and one blob, scripted job changes, an echoing capture session. Every call records
// its method name and request so a test can check what a route or RPC translated to, and an
// error can be injected for the next call of any method.

#include <condition_variable>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <google/protobuf/message.h>

#include "server/service/service.h"

namespace a3d::server::testing {

inline constexpr char kAdminToken[] = "admin-secret";
inline constexpr char kAnalystToken[] = "analyst-secret";   // analyst of study 1 only

class FakeService final : public Service {
 public:
  FakeService();

  // The next call of `method` (e.g. "GetStudy") fails with `status`.
  void FailNext(const std::string& method, absl::Status status);
  // The request of the last call of `method`, as ShortDebugString(); "" when never called.
  std::string LastRequest(const std::string& method) const;
  std::string LastMethod() const;
  std::string LastCaller() const;   // token name of the last call's principal
  int Calls(const std::string& method) const;

  // The one stored blob: StatBlob and OpenBlob know `sha256`, nothing else.
  void SetBlob(std::string sha256, std::string bytes, std::string media_type);
  // Declares upload "u1" of `size_bytes` for study 1; AppendUpload checks offsets against it.
  void SetUpload(int64_t size_bytes);
  // Every AppendUpload chunk seen: (offset, data).
  std::vector<std::pair<int64_t, std::string>> AppendedChunks() const;
  // Job `id` and the versions it will move through (WaitForJobChange returns them in order,
  // then blocks until Shutdown or its timeout).
  void SetJob(pb::Job job, std::vector<pb::Job> changes);
  bool shut_down() const;

  // ------------------------------------------------------------------ Service
  absl::StatusOr<Principal> Authenticate(std::string_view bearer_token) override;
  absl::StatusOr<pb::CreateTokenResponse> CreateToken(const Principal&, const pb::CreateTokenRequest&) override;
  absl::StatusOr<pb::ListTokensResponse> ListTokens(const Principal&, const pb::ListTokensRequest&) override;
  absl::StatusOr<pb::TokenInfo> RevokeToken(const Principal&, const pb::RevokeTokenRequest&) override;
  absl::StatusOr<pb::TokenInfo> WhoAmI(const Principal&) override;
  absl::StatusOr<pb::Study> CreateStudy(const Principal&, const pb::CreateStudyRequest&) override;
  absl::StatusOr<pb::Study> GetStudy(const Principal&, const pb::GetStudyRequest&) override;
  absl::StatusOr<pb::ListStudiesResponse> ListStudies(const Principal&, const pb::ListStudiesRequest&) override;
  absl::StatusOr<pb::Participant> CreateParticipant(const Principal&, const pb::CreateParticipantRequest&) override;
  absl::StatusOr<pb::ListParticipantsResponse> ListParticipants(const Principal&, const pb::ListParticipantsRequest&) override;
  absl::StatusOr<pb::Scan> CreateScan(const Principal&, const pb::CreateScanRequest&) override;
  absl::StatusOr<pb::Scan> GetScan(const Principal&, const pb::GetScanRequest&) override;
  absl::StatusOr<pb::ListScansResponse> ListScans(const Principal&, const pb::ListScansRequest&) override;
  absl::StatusOr<pb::Recording> CreateRecording(const Principal&, const pb::CreateRecordingRequest&) override;
  absl::StatusOr<pb::Recording> GetRecording(const Principal&, const pb::GetRecordingRequest&) override;
  absl::StatusOr<pb::ListRecordingsResponse> ListRecordings(const Principal&, const pb::ListRecordingsRequest&) override;
  absl::StatusOr<pb::ListModelsResponse> ListModels(const Principal&, const pb::ListModelsRequest&) override;
  absl::StatusOr<pb::RoiDefinitions> SetRoiDefinitions(const Principal&, const pb::SetRoiDefinitionsRequest&) override;
  absl::StatusOr<pb::RoiDefinitions> GetRoiDefinitions(const Principal&, const pb::GetRoiDefinitionsRequest&) override;
  absl::StatusOr<pb::Roi> GetRoi(const Principal&, const pb::GetRoiRequest&) override;
  absl::StatusOr<pb::RoiDefinitions> PutRoi(const Principal&, const pb::PutRoiRequest&) override;
  absl::StatusOr<pb::RoiDefinitions> DeleteRoi(const Principal&, const pb::DeleteRoiRequest&) override;
  absl::StatusOr<pb::RoiDefinitions> DeleteRoiDefinitions(const Principal&, const pb::DeleteRoiDefinitionsRequest&) override;
  absl::StatusOr<pb::ModelRois> ListModelRois(const Principal&, const pb::ListModelRoisRequest&) override;
  absl::StatusOr<pb::ModelRois> ReplaceModelRois(const Principal&, const pb::ReplaceModelRoisRequest&) override;
  absl::StatusOr<pb::ModelRois> DeleteModelRoi(const Principal&, const pb::DeleteModelRoiRequest&) override;
  absl::StatusOr<pb::ModelRois> DeleteModelRois(const Principal&, const pb::DeleteModelRoisRequest&) override;
  absl::StatusOr<pb::ModelRois> SetModelManualRois(const Principal&, const pb::SetModelManualRoisRequest&) override;
  absl::StatusOr<pb::ModelRois> DeleteModelManualRois(const Principal&, const pb::DeleteModelManualRoisRequest&) override;
  absl::StatusOr<pb::ScanRoiPolygons> SetScanRoiPolygons(const Principal&, const pb::SetScanRoiPolygonsRequest&) override;
  absl::StatusOr<pb::ScanRoiPolygons> GetScanRoiPolygons(const Principal&, const pb::GetScanRoiPolygonsRequest&) override;
  absl::StatusOr<pb::ScanRoiPolygons> DeleteScanRoiPolygons(const Principal&, const pb::DeleteScanRoiPolygonsRequest&) override;
  absl::StatusOr<pb::Upload> CreateUpload(const Principal&, const pb::CreateUploadRequest&) override;
  absl::StatusOr<pb::Upload> GetUpload(const Principal&, const pb::GetUploadRequest&) override;
  absl::StatusOr<pb::Upload> AppendUpload(const Principal&, const pb::UploadChunk&) override;
  absl::StatusOr<pb::BlobRef> StatBlob(const Principal&, const pb::StatBlobRequest&) override;
  absl::StatusOr<std::unique_ptr<BlobReader>> OpenBlob(const Principal&, const pb::DownloadBlobRequest&) override;
  absl::StatusOr<pb::Job> SubmitJob(const Principal&, const pb::SubmitJobRequest&) override;
  absl::StatusOr<pb::Job> GetJob(const Principal&, const pb::GetJobRequest&) override;
  absl::StatusOr<pb::ListJobsResponse> ListJobs(const Principal&, const pb::ListJobsRequest&) override;
  absl::StatusOr<pb::Job> WaitForJobChange(const Principal&, const pb::JobId& id, int64_t after_version,
                                           std::chrono::milliseconds timeout) override;
  absl::StatusOr<pb::Job> CancelJob(const Principal&, const pb::CancelJobRequest&) override;
  absl::StatusOr<pb::LeaseJobResponse> LeaseJob(const Principal&, const pb::LeaseJobRequest&) override;
  absl::StatusOr<pb::HeartbeatResponse> Heartbeat(const Principal&, const pb::HeartbeatRequest&) override;
  absl::StatusOr<pb::Job> CompleteJob(const Principal&, const pb::CompleteJobRequest&) override;
  absl::StatusOr<std::unique_ptr<CaptureSession>> StartCapture(const Principal&) override;
  absl::StatusOr<pb::ListResultsResponse> ListResults(const Principal&, const pb::ListResultsRequest&) override;
  absl::StatusOr<pb::GetAoiStatisticsResponse> GetAoiStatistics(const Principal&, const pb::GetAoiStatisticsRequest&) override;
  ServiceMetrics Metrics() override;
  void Shutdown() override;

 private:
  // Records the call; returns an injected error for it, if any.
  absl::Status Enter(const std::string& method, const Principal& principal,
                     const google::protobuf::Message& request);

  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::map<std::string, absl::Status> failures_;
  std::map<std::string, std::string> last_request_;
  std::map<std::string, int> calls_;
  std::string last_method_;
  std::string last_caller_;
  std::vector<pb::Study> studies_;
  pb::Upload upload_;
  std::vector<std::pair<int64_t, std::string>> chunks_;
  pb::BlobRef blob_;
  std::string blob_bytes_;
  std::map<int64_t, pb::Job> jobs_;
  std::map<int64_t, std::deque<pb::Job>> job_changes_;
  bool shut_down_ = false;
};

}  // namespace a3d::server::testing

#pragma once
// The implementation of Service over SQLite (server/store/database.h) and the blob store.
// One connection guarded by `mu_`: SQLite serializes writers anyway, and a lab server's load
// (a few workers and agents) is far below what one connection sustains. Blocking work
// (hashing a finished upload, assembling a capture) runs outside the lock.

#include <atomic>
#include <condition_variable>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include "server/service/service.h"
#include "server/store/blob_store.h"
#include "server/store/database.h"
#include "server/store/upload_staging.h"

namespace a3d::server {

// What an action needs, checked by Authorize.
enum class Action {
  kReadStudy,       // any read within a study
  kWriteCaptures,   // participants, uploads, scans, recordings, capture streams
  kWriteAnalysis,   // ROI definitions, submitting and cancelling jobs
  kWorker,          // leasing and completing jobs
  kAdmin,           // studies and tokens
};

class ServiceImpl final : public Service {
 public:
  ServiceImpl(ServiceOptions options, std::unique_ptr<Database> db, std::unique_ptr<BlobStore> blobs);
  ~ServiceImpl() override;

  absl::Status Initialize(std::string* bootstrap_admin_token);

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

  // Used by the capture sessions (capture_session.cc).
  absl::StatusOr<pb::CaptureResponse> HandleCapture(const Principal& principal, std::string* session_id,
                                                    const pb::CaptureRequest& request);

 private:
  int64_t Now() const;
  // PermissionDenied naming the token, its role and what it may not do; checks the study
  // scope when study_id > 0.
  absl::Status Authorize(const Principal& principal, Action action, int64_t study_id) const;
  absl::Status RequireStudyExists(int64_t study_id);          // mu_ held
  absl::StatusOr<pb::Study> LoadStudy(int64_t study_id);     // mu_ held
  absl::StatusOr<pb::Participant> LoadParticipant(int64_t id);
  absl::StatusOr<pb::Scan> LoadScan(int64_t id);
  absl::StatusOr<pb::Recording> LoadRecording(int64_t id);
  absl::StatusOr<pb::Job> LoadJob(int64_t id);
  absl::StatusOr<pb::TokenInfo> LoadToken(int64_t id);
  absl::StatusOr<pb::BlobRef> LoadBlob(std::string_view sha256);
  // NotFound unless the blob is stored and referenced by `study_id`.
  absl::StatusOr<pb::BlobRef> RequireStudyBlob(std::string_view sha256, int64_t study_id);
  absl::Status LinkBlobToStudy(std::string_view sha256, int64_t study_id);
  // Records a blob the store now holds and links it to the study (mu_ held).
  absl::StatusOr<pb::BlobRef> RecordBlob(const std::string& sha256, int64_t size_bytes,
                                         const std::string& media_type, int64_t study_id);
  // Checks that `tree` is a FileTree blob of the study whose every file is stored too.
  absl::Status RequireStoredTree(const pb::BlobRef& tree, int64_t study_id);
  // Hashes a local file and moves it into the store as a blob of the study; the file is
  // consumed (mu_ NOT held).
  absl::StatusOr<pb::BlobRef> MoveFileIntoStore(const std::filesystem::path& file, int64_t study_id,
                                        const std::string& media_type);
  absl::StatusOr<pb::BlobRef> StoreBytes(const std::string& bytes, int64_t study_id,
                                         const std::string& media_type);
  // Stores every file of `dir` (consuming them) and the FileTree listing them.
  absl::StatusOr<pb::BlobRef> StoreFolderAsTree(const std::filesystem::path& dir, int64_t study_id);
  absl::StatusOr<pb::Upload> LoadUpload(std::string_view upload_id);
  // A capture session whose finish registers a scan or recording: marked finished, with
  // the response the agent gets, in the same transaction as the registration, so a crash
  // leaves either both or neither (the agent's repeated finish then registers it once).
  struct FinishingCapture {
    std::string session_id;
    int64_t committed_seq = 0;
  };
  absl::StatusOr<pb::Scan> RegisterScan(const Principal&, const pb::CreateScanRequest&, const FinishingCapture* capture);
  absl::StatusOr<pb::Recording> RegisterRecording(const Principal&, const pb::CreateRecordingRequest&,
                                                  const FinishingCapture* capture);
  absl::Status MarkCaptureFinished(const FinishingCapture& capture, const pb::JobSubject& subject, int64_t ingest_job_id);
  // The first column of every row of `sql`, whose one parameter is `parameter` (mu_ held).
  absl::StatusOr<std::vector<int64_t>> QueryIds(std::string_view sql, int64_t parameter);
  // Queues the ingest job of a new scan or recording row and links it (mu_ held, in the
  // transaction that inserted the row).
  absl::StatusOr<int64_t> QueueIngestJob(int64_t study_id, const pb::JobSubject& subject,
                                         const std::string& tree_sha256, std::string_view table, int64_t row_id);

  // Jobs (mu_ held).
  absl::StatusOr<pb::Job> InsertJob(int64_t study_id, const std::string& type, const pb::JobSubject& subject,
                                    const std::map<std::string, pb::BlobRef>& inputs,
                                    const std::vector<int64_t>& depends_on, int max_attempts,
                                    const std::string& parameters_json);
  absl::Status UpdateJobState(int64_t job_id, pb::JobState state, const std::string& last_error);
  absl::Status FailDependents(int64_t job_id, const std::string& reason);
  absl::Status ExpireLeases();
  absl::Status OnJobSucceeded(const pb::Job& job, const pb::CompleteJobRequest& request);
  absl::Status RecordModel(const pb::Job& job, const pb::CompleteJobRequest& request);
  // The file `file` of the newest model of the scan, or nullopt when it has none.
  absl::StatusOr<std::optional<pb::BlobRef>> NewestModelFile(int64_t scan_id, const std::string& file);
  absl::Status OnJobFailedFinally(const pb::Job& job, const std::string& error);
  // Inputs from other jobs' results (job_inputs.cc): sets what it finds into `inputs`;
  // with `required`, FailedPrecondition naming what is missing and how to make it.
  absl::Status ResolveJobInputs(const pb::Job& job, bool required, std::map<std::string, pb::BlobRef>* inputs);
  // Parameter scan_id of the job (0 when absent); InvalidArgument unless a scan of its study.
  absl::StatusOr<int64_t> ScanIdParameter(const pb::Job& job);
  absl::StatusOr<std::vector<pb::Model>> StudyModels(int64_t study_id);  // newest first
  absl::StatusOr<std::vector<pb::Job>> SucceededJobs(int64_t study_id, const std::string& type);  // newest first
  absl::StatusOr<std::vector<pb::Job>> SucceededDependencies(const pb::Job& job, const std::string& type);
  absl::StatusOr<std::optional<pb::Model>> ModelForJob(const pb::Job& job);
  absl::StatusOr<std::optional<pb::Job>> LocalizationForJob(const pb::Job& job);
  absl::StatusOr<std::optional<pb::BlobRef>> MeshForJob(const pb::Job& job, const std::optional<pb::Job>& localization,
                                                        int64_t* scan_id);
  // ROIs (rois.cc; mu_ held unless said otherwise).
  absl::StatusOr<pb::BlobRef> StoreBytesLocked(const std::string& bytes, int64_t study_id, const std::string& media_type);
  absl::StatusOr<pb::RoiDefinitions> LoadRoiDefinitions(int64_t study_id);
  // Checks the whole set and replaces the study's definitions with it in one transaction:
  // the rows, roi_definitions.json and the folder (an empty set removes them).
  absl::StatusOr<pb::RoiDefinitions> StoreRoiDefinitions(int64_t study_id, const std::vector<pb::Roi>& rois);
  // Decodes every part's image, setting width and height; InvalidArgument naming the ROI,
  // the part and the file otherwise (mu_ NOT held: reads the blobs).
  absl::Status ProbeRoiImages(std::vector<pb::Roi>* rois);
  absl::StatusOr<pb::Model> LoadModel(int64_t model_id);
  absl::StatusOr<pb::ModelRois> LoadModelRois(const pb::Model& model);
  absl::Status SaveModelRois(const pb::ModelRois& rois);  // no files: removes the row
  absl::Status RecordModelRois(const pb::Job& job, const pb::CompleteJobRequest& request);
  absl::StatusOr<std::optional<pb::ScanRoiPolygons>> LoadScanRoiPolygons(int64_t scan_id);
  // The model's manual 3D ROIs (rois3d.json), or nullopt.
  absl::StatusOr<std::optional<pb::BlobRef>> ModelManualRois(int64_t model_id);
  // Inputs of detect-rois and project-rois (job_inputs.cc).
  absl::Status ResolveRoiJobInputs(const pb::Job& job, bool required, std::map<std::string, pb::BlobRef>* inputs);
  struct ProjectionInputs {
    std::optional<pb::BlobRef> trajectory;  // the model's poses
    std::optional<pb::BlobRef> mesh;        // fused in the same frame when one is
    std::optional<pb::BlobRef> rois3d;      // the model's manual 3D ROIs
  };
  absl::StatusOr<ProjectionInputs> ProjectionMeshAndPoses(const pb::Job& job);
  // map-gaze's ROI-labelled mesh: a project-rois dependency's mesh_rois, else that of the model
  // the recording was localized in (or of the scan `scan_id` names, or the study's newest).
  absl::StatusOr<std::optional<pb::BlobRef>> FreeSpaceForMesh(int64_t study_id, const pb::BlobRef& mesh);
  absl::StatusOr<std::optional<pb::BlobRef>> LabelledMeshForJob(const pb::Job& job, const std::optional<pb::Job>& localization);
  // Fails a queued job that can never run (mu_ held, in a transaction), and its dependents.
  absl::Status FailQueuedJob(const pb::Job& job, const std::string& error);
  void NotifyJobChange();
  void ReaperLoop();

  ServiceOptions options_;
  std::unique_ptr<Database> db_;
  std::unique_ptr<BlobStore> blobs_;
  std::unique_ptr<UploadStaging> staging_;
  std::filesystem::path captures_dir_;

  mutable std::mutex mu_;
  std::condition_variable job_changed_;
  int64_t job_change_epoch_ = 0;
  bool shutdown_ = false;
  std::thread reaper_;

  std::mutex upload_locks_mu_;
  std::map<std::string, std::shared_ptr<std::mutex>> upload_locks_;
  std::mutex capture_locks_mu_;
  std::map<std::string, std::shared_ptr<std::mutex>> capture_locks_;
  std::atomic<int64_t> uploaded_bytes_total_{0};
};

// Protobuf JSON helpers for the *_json columns.
std::string ToJson(const google::protobuf::Message& message);
absl::Status FromJson(std::string_view json, google::protobuf::Message* message, std::string_view what);
std::string RandomHex(int bytes);
// List paging (common.proto PageRequest): the token is the last id of the previous page.
absl::StatusOr<int64_t> ParsePageToken(const std::string& token);
int PageSize(const pb::PageRequest& page);
const char* RoleName(pb::Role role);

}  // namespace a3d::server

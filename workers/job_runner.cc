#include "workers/job_runner.h"

#include <google/protobuf/util/json_util.h>

#include <random>
#include <thread>

#include "absl/strings/str_cat.h"
#include "core/util/logging.h"
#include "core/util/status.h"
#include "proto/rpc/blob_transfer.h"
#include "proto/rpc/channel.h"

namespace a3d::workers {
namespace pb = ::attention3d::v1;
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

// Progress shares of the three phases of a job.
constexpr double kDownloadShare = 0.05;
constexpr double kUploadShare = 0.05;

std::string SubjectKind(const pb::JobSubject& subject) {
  switch (subject.subject_case()) {
    case pb::JobSubject::kScanId: return "scan";
    case pb::JobSubject::kRecordingId: return "recording";
    case pb::JobSubject::kStudyId: return "study";
    default: return "";
  }
}

absl::StatusOr<json> StructToJson(const google::protobuf::Struct& value) {
  std::string text;
  if (!google::protobuf::util::MessageToJsonString(value, &text).ok()) {
    return absl::InvalidArgumentError("job parameters cannot be converted to JSON");
  }
  json parsed = json::parse(text, nullptr, false);
  if (parsed.is_discarded()) return absl::InvalidArgumentError("job parameters are not valid JSON");
  return parsed;
}

absl::StatusOr<google::protobuf::Struct> JsonToStruct(const json& value) {
  google::protobuf::Struct result;
  const auto status = google::protobuf::util::JsonStringToMessage(value.dump(), &result);
  if (!status.ok()) return absl::InternalError(absl::StrCat("summary is not a JSON object: ", status.ToString()));
  return result;
}

// One leased job: the shared state of the job thread and its heartbeat thread.
class LeasedJob {
 public:
  LeasedJob(pb::WorkerService::Stub& workers, pb::BlobService::Stub& blobs, const pb::LeaseJobResponse& lease,
            std::string worker_id, const WorkerOptions& options, const StopSignal& stop)
      : workers_(workers), blobs_(blobs), lease_(lease), job_(lease.job()), worker_id_(std::move(worker_id)),
        options_(options), stop_(stop), name_(absl::StrCat("job ", job_.id().value(), " (", job_.type(), ")")) {}

  JobOutcome Run();

 private:
  void SetProgress(double fraction, std::string_view message);
  void Heartbeat();
  void HeartbeatLoop();
  bool ShouldStop() const { return lost_ || cancel_requested_ || stop_.abandon_requested(); }
  rpc::TransferOptions Transfer(double base, double share, std::string message);
  absl::StatusOr<StageResult> DownloadAndRun(const fs::path& job_dir);
  absl::StatusOr<google::protobuf::Map<std::string, pb::BlobRef>> UploadOutputs(const StageResult& result,
                                                                              const fs::path& output_dir);
  JobOutcome Complete(pb::CompleteJobRequest request);
  JobOutcome Fail(const absl::Status& status, bool retryable);
  JobOutcome Finish(const absl::StatusOr<StageResult>& result, const fs::path& output_dir);

  pb::WorkerService::Stub& workers_;
  pb::BlobService::Stub& blobs_;
  const pb::LeaseJobResponse& lease_;
  const pb::Job& job_;
  const std::string worker_id_;
  const WorkerOptions& options_;
  const StopSignal& stop_;
  const std::string name_;
  std::filesystem::path job_dir_;

  std::mutex mutex_;
  std::condition_variable done_changed_;
  bool done_ = false;
  double fraction_ = 0;
  std::string message_ = "starting";
  std::atomic<bool> lost_{false};
  std::atomic<bool> cancel_requested_{false};
  std::atomic<bool> completed_{false};
};

void LeasedJob::SetProgress(double fraction, std::string_view message) {
  std::lock_guard<std::mutex> lock(mutex_);
  fraction_ = std::clamp(fraction, 0.0, 1.0);
  message_ = std::string(message);
}

void LeasedJob::Heartbeat() {
  pb::HeartbeatRequest request;
  *request.mutable_id() = job_.id();
  request.set_lease_token(lease_.lease_token());
  request.set_lease_duration_ms(options_.lease.count());
  {
    std::lock_guard<std::mutex> lock(mutex_);
    request.set_progress_fraction(fraction_);
    request.set_progress_message(message_);
  }
  grpc::ClientContext context;
  rpc::PrepareContext(&context, options_.token, options_.call_timeout);
  pb::HeartbeatResponse response;
  const absl::Status status = rpc::FromGrpc(workers_.Heartbeat(&context, request, &response));
  if (status.ok()) {
    if (response.cancel_requested() && !cancel_requested_.exchange(true)) {
      A3D_LOG_INFO("{}: cancel requested; stopping", name_);
    }
  } else if (rpc::IsTransient(status)) {
    A3D_LOG_WARN("{}: heartbeat failed ({}); the lease holds until it expires", name_, std::string(status.message()));
  } else if (!completed_) {  // after CompleteJob the server rightly refuses the old lease
    // FAILED_PRECONDITION: the lease expired or went to another worker.
    A3D_LOG_WARN("{}: lease lost ({}); dropping the job's work", name_, std::string(status.message()));
    lost_ = true;
  }
}

void LeasedJob::HeartbeatLoop() {
  const auto interval = std::max(options_.lease / 3, std::chrono::milliseconds(10));
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(mutex_);
      if (done_changed_.wait_for(lock, interval, [this] { return done_; })) return;
    }
    Heartbeat();
    if (lost_) return;
  }
}

rpc::TransferOptions LeasedJob::Transfer(double base, double share, std::string message) {
  rpc::TransferOptions transfer;
  transfer.token = options_.token;
  transfer.chunk_bytes = options_.chunk_bytes;
  transfer.progress = [this, base, share, message = std::move(message)](int64_t done, int64_t total) {
    SetProgress(base + share * (total > 0 ? static_cast<double>(done) / static_cast<double>(total) : 1.0), message);
  };
  return transfer;
}

absl::StatusOr<StageResult> LeasedJob::DownloadAndRun(const fs::path& job_dir) {
  const auto tree = job_.inputs().find("tree");
  if (tree == job_.inputs().end()) {
    return absl::InvalidArgumentError(absl::StrCat(name_, " has no input 'tree'"));
  }
  const fs::path input_dir = job_dir / "input", output_dir = job_dir / "output";
  absl::Status status = rpc::DownloadTree(blobs_, tree->second, input_dir, Transfer(0, kDownloadShare, "downloading inputs"));
  if (!status.ok()) return Annotate(status, "downloading input 'tree'");
  std::error_code error;
  fs::create_directories(output_dir, error);
  if (error) return absl::InternalError(absl::StrCat(output_dir.string(), ": cannot create: ", error.message()));
  A3D_ASSIGN_OR_RETURN(json parameters, StructToJson(job_.parameters()));
  StageContext context{input_dir, output_dir, std::move(parameters), SubjectKind(job_.subject()),
                       Progress([this](double fraction, std::string_view message) {
                                  SetProgress(kDownloadShare + (1 - kDownloadShare - kUploadShare) * fraction, message);
                                },
                                [this] { return ShouldStop(); }),
                       {}};
  // Other inputs sit next to the input folder: single files (fuse-mesh's "trajectory"), or
  // folders when the blob is a FileTree (localize-recording's "model").
  for (const auto& [name, blob] : job_.inputs()) {
    if (name == "tree") continue;
    const fs::path target = job_dir / "input_files" / name;
    fs::create_directories(target.parent_path(), error);
    if (error) return absl::InternalError(absl::StrCat(target.parent_path().string(), ": cannot create: ", error.message()));
    const rpc::TransferOptions transfer = Transfer(0, kDownloadShare, absl::StrCat("downloading input '", name, "'"));
    absl::Status downloaded = blob.media_type() == rpc::kTreeMediaType
                                  ? rpc::DownloadTree(blobs_, blob, target, transfer)
                                  : rpc::DownloadBlobToFile(blobs_, blob, target, transfer);
    if (!downloaded.ok()) return Annotate(downloaded, absl::StrCat("downloading input '", name, "'"));
    context.input_files[name] = target;
  }
  const StageRunner run = options_.run_stage ? options_.run_stage : [](const std::string& type, const StageContext& c) {
    return RunStage(type, c);
  };
  return run(job_.type(), context);
}

absl::StatusOr<google::protobuf::Map<std::string, pb::BlobRef>> LeasedJob::UploadOutputs(const StageResult& result,
                                                                                       const fs::path& output_dir) {
  google::protobuf::Map<std::string, pb::BlobRef> outputs;
  for (size_t i = 0; i < result.outputs.size(); ++i) {
    const auto& [name, relative] = result.outputs[i];
    if (lost_) return absl::AbortedError("lease lost");
    const double base = 1 - kUploadShare + kUploadShare * static_cast<double>(i) / result.outputs.size();
    // A folder output (a model) goes up as a FileTree of per-file blobs.
    const rpc::TransferOptions transfer = Transfer(base, kUploadShare / result.outputs.size(), absl::StrCat("uploading ", name));
    std::error_code error;
    absl::StatusOr<pb::BlobRef> blob =
        fs::is_directory(output_dir / relative, error)
            ? rpc::UploadTree(blobs_, job_.study_id().value(), output_dir / relative, transfer)
            : rpc::UploadFile(blobs_, job_.study_id().value(), output_dir / relative, rpc::MediaTypeForPath(relative),
                              transfer);
    if (!blob.ok()) return Annotate(blob.status(), absl::StrCat("uploading output '", name, "'"));
    outputs[name] = *std::move(blob);
  }
  return outputs;
}

JobOutcome LeasedJob::Complete(pb::CompleteJobRequest request) {
  *request.mutable_id() = job_.id();
  request.set_lease_token(lease_.lease_token());
  rpc::Backoff backoff(options_.max_retry_delay);
  for (;;) {
    grpc::ClientContext context;
    rpc::PrepareContext(&context, options_.token, options_.call_timeout);
    pb::Job job;
    const absl::Status status = rpc::FromGrpc(workers_.CompleteJob(&context, request, &job));
    if (status.ok()) {
      completed_ = true;
      break;
    }
    if (!rpc::IsTransient(status)) {
      A3D_LOG_WARN("{}: the server refused the completion ({}); dropping the job", name_, std::string(status.message()));
      return JobOutcome::kLost;
    }
    const auto delay = backoff.Next();
    A3D_LOG_WARN("{}: completing failed ({}); retrying in {} ms", name_, std::string(status.message()), delay.count());
    if (stop_.WaitForAbandon(delay)) {
      A3D_LOG_WARN("{}: abandoned before the server heard the result; its lease will expire", name_);
      return JobOutcome::kLost;
    }
  }
  if (request.succeeded()) return JobOutcome::kSucceeded;
  return request.cancelled() ? JobOutcome::kCancelled : JobOutcome::kFailed;
}

JobOutcome LeasedJob::Fail(const absl::Status& status, bool retryable) {
  A3D_LOG_WARN("{} failed ({}): {}", name_, retryable ? "will be retried" : "bad input", status.ToString());
  // The reason names files as they are in the upload, not in this worker's job folder.
  std::string error(status.message());
  // Extra inputs become their input name ("model/keyframes.bin: truncated ...").
  for (const std::string& prefix : {(job_dir_ / "input").string() + "/", (job_dir_ / "input_files").string() + "/"}) {
    for (size_t at; (at = error.find(prefix)) != std::string::npos;) error.erase(at, prefix.size());
  }
  pb::CompleteJobRequest request;
  request.set_succeeded(false);
  request.set_error(error);
  request.set_retryable(retryable);
  return Complete(std::move(request));
}

JobOutcome LeasedJob::Finish(const absl::StatusOr<StageResult>& result, const fs::path& output_dir) {
  if (lost_) return JobOutcome::kLost;
  if (cancel_requested_) {
    A3D_LOG_INFO("{}: cancelled", name_);
    pb::CompleteJobRequest request;
    request.set_succeeded(false);
    request.set_cancelled(true);
    request.set_error("cancelled");
    return Complete(std::move(request));
  }
  if (stop_.abandon_requested()) {
    return Fail(absl::AbortedError(absl::StrCat("worker ", worker_id_, " stopped before finishing")), true);
  }
  if (!result.ok()) return Fail(result.status(), !IsBadInput(result.status()));
  absl::StatusOr<google::protobuf::Map<std::string, pb::BlobRef>> outputs = UploadOutputs(*result, output_dir);
  if (lost_) return JobOutcome::kLost;
  if (!outputs.ok()) return Fail(outputs.status(), true);
  absl::StatusOr<google::protobuf::Struct> summary = JsonToStruct(result->summary);
  if (!summary.ok()) return Fail(summary.status(), true);
  pb::CompleteJobRequest request;
  request.set_succeeded(true);
  *request.mutable_outputs() = *std::move(outputs);
  *request.mutable_result_summary() = *std::move(summary);
  const JobOutcome outcome = Complete(std::move(request));
  if (outcome == JobOutcome::kSucceeded) A3D_LOG_INFO("{} succeeded: {}", name_, result->headline);
  return outcome;
}

JobOutcome LeasedJob::Run() {
  A3D_LOG_INFO("{} leased by {} (attempt {} of {})", name_, worker_id_, job_.attempts(), job_.max_attempts());
  // The first heartbeat is sent before any work: a lease already gone costs nothing.
  Heartbeat();
  if (lost_) return JobOutcome::kLost;
  std::random_device seed;
  const fs::path root = options_.work_dir.empty() ? fs::temp_directory_path() : options_.work_dir;
  job_dir_ = root / absl::StrCat("a3d-job-", job_.id().value(), "-", seed());
  std::thread heartbeats([this] { HeartbeatLoop(); });
  const absl::StatusOr<StageResult> result = DownloadAndRun(job_dir_);
  const JobOutcome outcome = Finish(result, job_dir_ / "output");
  {
    std::lock_guard<std::mutex> lock(mutex_);
    done_ = true;
  }
  done_changed_.notify_all();
  heartbeats.join();
  if (outcome == JobOutcome::kLost) A3D_LOG_WARN("{}: dropped (lease lost)", name_);
  std::error_code error;
  if (!options_.keep_job_dirs) fs::remove_all(job_dir_, error);
  return outcome;
}

}  // namespace

JobOutcome RunLeasedJob(pb::WorkerService::Stub& workers, pb::BlobService::Stub& blobs,
                        const pb::LeaseJobResponse& lease, const std::string& worker_id, const WorkerOptions& options,
                        const StopSignal& stop) {
  LeasedJob job(workers, blobs, lease, worker_id, options, stop);
  return job.Run();
}

}  // namespace a3d::workers

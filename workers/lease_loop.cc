#include "workers/lease_loop.h"

#include <unistd.h>

#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/util/logging.h"
#include "core/util/status.h"
#include "proto/rpc/channel.h"
#include "workers/job_runner.h"

namespace a3d::workers {
namespace pb = ::attention3d::v1;

void StopSignal::RequestStop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  changed_.notify_all();
}

void StopSignal::RequestAbandon() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
    abandon_ = true;
  }
  changed_.notify_all();
}

bool StopSignal::WaitForStop(std::chrono::milliseconds timeout) const {
  std::unique_lock<std::mutex> lock(mutex_);
  return changed_.wait_for(lock, timeout, [this] { return stop_.load(); });
}

bool StopSignal::WaitForAbandon(std::chrono::milliseconds timeout) const {
  std::unique_lock<std::mutex> lock(mutex_);
  return changed_.wait_for(lock, timeout, [this] { return abandon_.load(); });
}

absl::Status WorkerOptions::Validate() const {
  if (concurrency < 1 || concurrency > 256) {
    return absl::InvalidArgumentError(absl::StrCat("concurrency must be in [1, 256], got ", concurrency));
  }
  if (lease < std::chrono::milliseconds(30)) {
    return absl::InvalidArgumentError(absl::StrCat("lease must be at least 30 ms, got ", lease.count(), " ms"));
  }
  if (chunk_bytes < 1) return absl::InvalidArgumentError("chunk_bytes must be positive");
  for (const std::string& type : job_types) {
    const std::vector<std::string> known = StageNames();
    if (!run_stage && std::find(known.begin(), known.end(), type) == known.end()) {
      return absl::InvalidArgumentError(
          absl::StrCat("job type '", type, "' is not a stage of this worker (known: ", absl::StrJoin(known, ", "), ")"));
    }
  }
  return absl::OkStatus();
}

namespace {

std::string DefaultWorkerId() {
  char host[256] = {};
  if (gethostname(host, sizeof(host) - 1) != 0) std::snprintf(host, sizeof(host), "worker");
  return absl::StrCat(host, ":", getpid());
}

// Codes that retrying cannot fix: the loop stops with them.
bool IsFatal(const absl::Status& status) {
  switch (status.code()) {
    case absl::StatusCode::kUnauthenticated:
    case absl::StatusCode::kPermissionDenied:
    case absl::StatusCode::kUnimplemented:
    case absl::StatusCode::kInvalidArgument:
      return true;
    default:
      return false;
  }
}

class Worker {
 public:
  Worker(const std::shared_ptr<grpc::Channel>& channel, const WorkerOptions& options, StopSignal& stop)
      : workers_(pb::WorkerService::NewStub(channel)), blobs_(pb::BlobService::NewStub(channel)),
        options_(options), stop_(stop) {
    if (options_.worker_id.empty()) options_.worker_id = DefaultWorkerId();
    if (options_.job_types.empty()) options_.job_types = StageNames();
  }

  absl::StatusOr<WorkerStats> Run() {
    std::vector<std::thread> threads;
    for (int k = 0; k < options_.concurrency; ++k) {
      const std::string id = options_.concurrency == 1 ? options_.worker_id : absl::StrCat(options_.worker_id, "/", k);
      threads.emplace_back([this, id] { Loop(id); });
    }
    for (std::thread& thread : threads) thread.join();
    std::lock_guard<std::mutex> lock(mutex_);
    if (!fatal_.ok()) return fatal_;
    return stats_;
  }

 private:
  void Loop(const std::string& worker_id) {
    A3D_LOG_INFO("{}: leasing {} jobs", worker_id, absl::StrJoin(options_.job_types, ", "));
    rpc::Backoff idle(options_.max_idle_delay), retry(options_.max_retry_delay);
    bool server_away = false;
    while (!stop_.stop_requested()) {
      pb::LeaseJobResponse lease;
      const absl::Status status = Lease(worker_id, &lease);
      if (!status.ok()) {
        if (IsFatal(status)) return Fatal(Annotate(status, "leasing a job"));
        {
          std::lock_guard<std::mutex> lock(mutex_);
          ++stats_.lease_errors;
        }
        const auto delay = retry.Next();
        if (!server_away) A3D_LOG_WARN("{}: cannot lease ({}); retrying with backoff", worker_id, std::string(status.message()));
        A3D_LOG_DEBUG("{}: lease failed ({}); next try in {} ms", worker_id, std::string(status.message()), delay.count());
        server_away = true;
        stop_.WaitForStop(delay);
        continue;
      }
      if (server_away) A3D_LOG_INFO("{}: the server answers again", worker_id);
      server_away = false;
      retry.Reset();
      if (!lease.leased()) {
        if (options_.once) break;
        stop_.WaitForStop(idle.Next());
        continue;
      }
      idle.Reset();
      Count(RunLeasedJob(*workers_, *blobs_, lease, worker_id, options_, stop_));
    }
    A3D_LOG_INFO("{}: stopped", worker_id);
  }

  absl::Status Lease(const std::string& worker_id, pb::LeaseJobResponse* lease) {
    pb::LeaseJobRequest request;
    request.set_worker_id(worker_id);
    for (const std::string& type : options_.job_types) request.add_job_types(type);
    request.set_lease_duration_ms(options_.lease.count());
    grpc::ClientContext context;
    rpc::PrepareContext(&context, options_.token, options_.call_timeout);
    return rpc::FromGrpc(workers_->LeaseJob(&context, request, lease));
  }

  void Count(JobOutcome outcome) {
    std::lock_guard<std::mutex> lock(mutex_);
    switch (outcome) {
      case JobOutcome::kSucceeded: ++stats_.succeeded; break;
      case JobOutcome::kFailed: ++stats_.failed; break;
      case JobOutcome::kCancelled: ++stats_.cancelled; break;
      case JobOutcome::kLost: ++stats_.lost; break;
    }
  }

  void Fatal(const absl::Status& status) {
    A3D_LOG_ERROR("{}", status.ToString());
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (fatal_.ok()) fatal_ = status;
    }
    stop_.RequestStop();
  }

  std::unique_ptr<pb::WorkerService::Stub> workers_;
  std::unique_ptr<pb::BlobService::Stub> blobs_;
  WorkerOptions options_;
  StopSignal& stop_;
  std::mutex mutex_;
  WorkerStats stats_;
  absl::Status fatal_;
};

}  // namespace

absl::StatusOr<WorkerStats> RunWorker(const std::shared_ptr<grpc::Channel>& channel, const WorkerOptions& options,
                                      StopSignal& stop) {
  A3D_RETURN_IF_ERROR(options.Validate());
  Worker worker(channel, options, stop);
  return worker.Run();
}

}  // namespace a3d::workers

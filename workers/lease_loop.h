#pragma once
// a3d-worker's server mode: N loops that lease jobs from a3d-server (WorkerService), fetch
// their inputs (BlobService), run the stage while heartbeating its progress, upload the
// outputs and complete the job. The server may be away or restart at any time: every call
// is retried with backoff, and a lease the server no longer honours (FAILED_PRECONDITION)
// makes the worker drop that job's work, so nothing is completed twice.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "absl/status/statusor.h"
#include "workers/stage.h"

namespace a3d::workers {

// Asks the loops to stop. Stop: lease nothing more, finish the jobs in hand. Abandon: also
// stop running stages; their jobs are completed as retryable failures for another worker.
// Thread-safe; the waits wake as soon as a request arrives.
class StopSignal {
 public:
  void RequestStop();
  void RequestAbandon();  // implies RequestStop
  bool stop_requested() const { return stop_.load(); }
  bool abandon_requested() const { return abandon_.load(); }
  // Wait up to `timeout`; true when the request came (the wait ended early or before).
  bool WaitForStop(std::chrono::milliseconds timeout) const;
  bool WaitForAbandon(std::chrono::milliseconds timeout) const;

 private:
  mutable std::mutex mutex_;
  mutable std::condition_variable changed_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> abandon_{false};
};

using StageRunner = std::function<absl::StatusOr<StageResult>(const std::string& type, const StageContext& context)>;

struct WorkerOptions {
  std::string worker_id;    // empty: "<host>:<pid>"; loops of one process add "/<k>"
  std::string token;        // bearer token (role worker or admin)
  int concurrency = 1;
  std::chrono::milliseconds lease{30'000};   // heartbeats every lease / 3
  bool once = false;        // return when the queue is empty (tests, scripts)
  std::filesystem::path work_dir;            // job folders go here; empty: the system temp dir
  std::chrono::milliseconds max_idle_delay{1'000};   // polling while the queue is empty
  std::chrono::milliseconds max_retry_delay{5'000};  // reconnecting while the server is away
  std::chrono::milliseconds call_timeout{15'000};    // deadline of lease, heartbeat, complete calls
  int64_t chunk_bytes = int64_t{1} << 20;
  std::vector<std::string> job_types;        // empty: every stage in the registry
  StageRunner run_stage;                     // empty: RunStage (tests inject their own)
  bool keep_job_dirs = false;                // leave each job's folder behind (debugging)

  absl::Status Validate() const;
};

struct WorkerStats {
  int64_t succeeded = 0;
  int64_t failed = 0;
  int64_t cancelled = 0;
  int64_t lost = 0;  // leases the server took back; the work was dropped
  int64_t lease_errors = 0;  // LeaseJob calls that failed (server away, restarting)
};

// Runs the loops until `stop` is requested (or, with `once`, each loop finds the queue
// empty). Returns an error only for what retrying cannot fix (a refused token, no
// permission, a server without the worker API); it then also requests `stop`.
absl::StatusOr<WorkerStats> RunWorker(const std::shared_ptr<grpc::Channel>& channel, const WorkerOptions& options,
                                      StopSignal& stop);

}  // namespace a3d::workers

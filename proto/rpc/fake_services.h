#pragma once
// Test support (compiled into tests only): an in-memory BlobService and WorkerService on a
// loopback port, with just enough of a3d-server's behaviour for the transfer client and
// the worker loop, plus fault injection (dropped streams, lost leases, cancellations).

#include <chrono>
#include <condition_variable>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "attention3d/v1/blobs.grpc.pb.h"
#include "attention3d/v1/jobs.grpc.pb.h"

namespace a3d::testing {

// State shared by both fake services; every change notifies `changed`.
struct FakeState {
  std::mutex mutex;
  std::condition_variable changed;
  std::string token;  // expected bearer token; empty: any

  // Blobs.
  std::map<std::string, std::string> blobs;  // sha256 -> bytes (tests may corrupt them)
  std::map<std::string, attention3d::v1::Upload> uploads;
  std::map<std::string, std::string> upload_data;
  int64_t download_chunk_bytes = 64 * 1024;
  // Faults, each once: end an UploadChunks stream with UNAVAILABLE after it committed this
  // many bytes; end a DownloadBlob stream with UNAVAILABLE after sending this many.
  std::optional<int64_t> fail_upload_stream_after_bytes;
  std::optional<int64_t> fail_download_stream_after_bytes;
  int upload_streams = 0;
  int64_t upload_bytes_received = 0;
  int download_streams = 0;

  // Jobs.
  std::vector<attention3d::v1::Job> jobs;
  std::map<int64_t, std::string> lease_tokens;  // job id -> current token
  int lease_requests = 0;
  int leases_granted = 0;
  std::vector<attention3d::v1::HeartbeatRequest> heartbeats;
  std::vector<attention3d::v1::CompleteJobRequest> completions;
  // Called for each heartbeat with a valid token (under `mutex`); may set cancel_requested,
  // or return an error, e.g. FAILED_PRECONDITION after calling RevokeLease.
  std::function<grpc::Status(const attention3d::v1::HeartbeatRequest&, attention3d::v1::HeartbeatResponse*)>
      heartbeat_hook;

  // Under `mutex`: the job's lease ends; `requeue` makes it leasable again (as an expired
  // lease does), else it fails.
  void RevokeLease(int64_t job_id, bool requeue);
  attention3d::v1::Job* FindJob(int64_t job_id);
  // Waits (up to `timeout`) until `done` holds; takes `mutex` itself.
  bool WaitFor(const std::function<bool()>& done, std::chrono::milliseconds timeout = std::chrono::seconds(30));
};

class FakeServer {
 public:
  // Listens on 127.0.0.1:`port` (0: any free port).
  explicit FakeServer(std::shared_ptr<FakeState> state, int port = 0);
  ~FakeServer();
  int port() const { return port_; }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  void Shutdown();

 private:
  std::shared_ptr<FakeState> state_;
  std::unique_ptr<grpc::Service> blobs_;
  std::unique_ptr<grpc::Service> workers_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
};

// Adds a queued job with input "tree" about a "scan" or "recording" to `state` (takes the
// mutex) and returns its id.
int64_t AddJob(FakeState& state, const std::string& type, const attention3d::v1::BlobRef& tree,
               const std::string& subject = "recording", int64_t study_id = 1);

}  // namespace a3d::testing

#pragma once
// Client-side plumbing shared by every program that talks to a3d-server over gRPC (the CLI,
// workers, the capture agent): channels with optional TLS, the bearer token, and the one
// mapping between absl::Status and grpc::Status (the server uses the same one).

#include <chrono>
#include <memory>
#include <string>

#include <grpcpp/grpcpp.h>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace a3d::rpc {

struct ChannelOptions {
  std::string address;       // "host:port"
  std::string token;         // API token sent as "authorization: Bearer <token>"
  std::string tls_ca_file;   // PEM of the CA that signed the server certificate; empty: plaintext
  std::string tls_server_name;  // override of the name checked in the certificate (tests)
  int64_t max_message_bytes = int64_t{64} << 20;
};

// A channel to the server; gzip is the default message compression.
absl::StatusOr<std::shared_ptr<grpc::Channel>> MakeChannel(const ChannelOptions& options);

// Adds the bearer token to a call, and a deadline when `timeout` is positive.
void PrepareContext(grpc::ClientContext* context, const std::string& token,
                    std::chrono::milliseconds timeout = std::chrono::milliseconds(0));

// The one place gRPC codes and absl codes are translated (they share numbering and meaning).
absl::Status FromGrpc(const grpc::Status& status);
grpc::Status ToGrpc(const absl::Status& status);

// True for failures worth retrying after a reconnect: UNAVAILABLE, DEADLINE_EXCEEDED,
// ABORTED, and UNKNOWN from a dropped stream. Not RESOURCE_EXHAUSTED: our server means a
// size limit by it (--max-upload-bytes, capture message size), which a retry cannot pass.
bool IsTransient(const absl::Status& status);

// Exponential backoff for reconnect loops: 100 ms doubling to `max_delay`.
class Backoff {
 public:
  explicit Backoff(std::chrono::milliseconds max_delay = std::chrono::milliseconds(5000))
      : max_delay_(max_delay) {}
  std::chrono::milliseconds Next();
  void Reset() { delay_ = std::chrono::milliseconds(0); }

 private:
  std::chrono::milliseconds max_delay_;
  std::chrono::milliseconds delay_{0};
};

}  // namespace a3d::rpc

#pragma once
// The REST front end (cpp-httplib): JSON under /v1/... in protobuf's JSON mapping, GET
// /healthz without a token, GET /metrics. Every route is a thin translation into the service
// layer; errors become HTTP statuses and the JSON error body through status_mapping.h only.
// docs/api.md lists the routes. The worker lease protocol and capture streaming are gRPC-only.

#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "server/api/request_metrics.h"
#include "server/service/service.h"

namespace a3d::server {

struct RestServerOptions {
  std::string bind_address = "127.0.0.1";
  int port = 0;                      // 0: any free port (see RestServer::port)
  std::string tls_cert_file;         // PEM; both or neither: HTTPS instead of HTTP
  std::string tls_key_file;
  // PUT /v1/uploads/{id} bodies reach AppendUpload in pieces of at most this many bytes
  // (the service's ServiceOptions::max_chunk_bytes).
  int64_t max_chunk_bytes = int64_t{4} << 20;
  int64_t max_json_bytes = int64_t{16} << 20;   // JSON request bodies; larger ones get 413
  int threads = 32;                  // concurrent requests (a job watch holds one)
};

class RestServer {
 public:
  // Binds and starts serving on a thread of its own. `service`, `http_counters` (counted
  // here) and `grpc_counters` (printed by /metrics) are not owned and must outlive the server.
  static absl::StatusOr<std::unique_ptr<RestServer>> Start(Service* service,
                                                           RequestCounters* http_counters,
                                                           const RequestCounters* grpc_counters,
                                                           RestServerOptions options);
  ~RestServer();  // Stop()
  RestServer(const RestServer&) = delete;
  RestServer& operator=(const RestServer&) = delete;

  int port() const;
  // Open job watches end at their next wake-up (call before Service::Shutdown wakes them).
  void BeginShutdown();
  // Stops listening and waits for the requests in flight; idempotent.
  void Stop();

 private:
  struct Impl;
  explicit RestServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace a3d::server

#pragma once
// ApiServer runs both front ends of a3d-server over one Service: gRPC (grpc_services.h)
// and REST/JSON (rest_server.h), on the same bind address, optionally both with TLS.

#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "server/service/service.h"

namespace a3d::server {

class ApiServer {
 public:
  struct Options {
    std::string bind_address = "127.0.0.1";  // loopback unless told otherwise
    int grpc_port = 0;                       // 0: any free port (see grpc_port())
    int http_port = 0;
    // PEM files, both or neither: TLS for gRPC and HTTPS for REST.
    std::string tls_cert_file;
    std::string tls_key_file;
    int64_t max_message_bytes = int64_t{64} << 20;   // gRPC messages, and REST JSON bodies
    int64_t max_chunk_bytes = int64_t{4} << 20;      // REST upload bodies per AppendUpload
    int http_threads = 32;
  };

  // Starts both servers; `service` is not owned and must outlive the ApiServer.
  static absl::StatusOr<std::unique_ptr<ApiServer>> Start(Service* service, Options options);
  ~ApiServer();  // Shutdown()
  ApiServer(const ApiServer&) = delete;
  ApiServer& operator=(const ApiServer&) = delete;

  int grpc_port() const;
  int http_port() const;

  // Calls service->Shutdown() first so blocked job watches return, then stops both servers,
  // giving calls in flight a short deadline. Idempotent.
  void Shutdown();

 private:
  struct Impl;
  explicit ApiServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace a3d::server

#include "server/api/api_server.h"

#include <chrono>
#include <fstream>
#include <mutex>
#include <sstream>

#include <grpcpp/grpcpp.h>

#include "absl/strings/str_cat.h"
#include "core/util/status.h"
#include "server/api/grpc_services.h"
#include "server/api/request_metrics.h"
#include "server/api/rest_server.h"

namespace a3d::server {

namespace {

// Calls still running this long after Shutdown() are cancelled.
constexpr std::chrono::milliseconds kShutdownGrace{2000};

absl::StatusOr<std::string> ReadPem(const std::string& path, std::string_view what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::InvalidArgumentError(absl::StrCat(ToAbsl(what), " ", ToAbsl(path), ": cannot open"));
  std::ostringstream text;
  text << in.rdbuf();
  if (text.str().find("-----BEGIN") == std::string::npos) {
    return absl::InvalidArgumentError(
        absl::StrCat(ToAbsl(what), " ", ToAbsl(path), ": not PEM (no -----BEGIN line)"));
  }
  return text.str();
}

// "host:port", with brackets around an IPv6 address.
std::string HostPort(const std::string& host, int port) {
  const bool ipv6 = host.find(':') != std::string::npos && host.front() != '[';
  return ipv6 ? absl::StrCat("[", ToAbsl(host), "]:", port) : absl::StrCat(ToAbsl(host), ":", port);
}

absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> GrpcCredentials(
    const ApiServer::Options& options) {
  if (options.tls_cert_file.empty()) return grpc::InsecureServerCredentials();
  A3D_ASSIGN_OR_RETURN(std::string cert, ReadPem(options.tls_cert_file, "TLS certificate"));
  A3D_ASSIGN_OR_RETURN(std::string key, ReadPem(options.tls_key_file, "TLS key"));
  grpc::SslServerCredentialsOptions ssl;
  ssl.pem_key_cert_pairs.push_back({key, cert});
  return grpc::SslServerCredentials(ssl);
}

}  // namespace

struct ApiServer::Impl {
  Service* service = nullptr;
  RequestCounters http_counters;
  RequestCounters grpc_counters;
  std::unique_ptr<GrpcFrontEnd> grpc_front_end;
  std::unique_ptr<grpc::Server> grpc_server;
  std::unique_ptr<RestServer> rest_server;
  int grpc_port = 0;
  std::once_flag shut_down;

  absl::Status StartGrpc(const Options& options) {
    A3D_ASSIGN_OR_RETURN(std::shared_ptr<grpc::ServerCredentials> credentials,
                         GrpcCredentials(options));
    grpc_front_end = std::make_unique<GrpcFrontEnd>(service, &grpc_counters);
    grpc::ServerBuilder builder;
    const std::string address = HostPort(options.bind_address, options.grpc_port);
    builder.AddListeningPort(address, credentials, &grpc_port);
    // gRPC sets SO_REUSEPORT by default: a second server on the same port would share it.
    builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
    builder.SetMaxReceiveMessageSize(static_cast<int>(options.max_message_bytes));
    builder.SetMaxSendMessageSize(static_cast<int>(options.max_message_bytes));
    grpc_front_end->RegisterWith(&builder);
    grpc_server = builder.BuildAndStart();
    if (grpc_server == nullptr || grpc_port == 0) {
      grpc_server.reset();
      return absl::UnavailableError(absl::StrCat("gRPC: cannot listen on ", ToAbsl(address),
                                                 " (in use, or not a local address?)"));
    }
    return absl::OkStatus();
  }

  absl::Status StartRest(const Options& options) {
    RestServerOptions rest;
    rest.bind_address = options.bind_address;
    rest.port = options.http_port;
    rest.tls_cert_file = options.tls_cert_file;
    rest.tls_key_file = options.tls_key_file;
    rest.max_chunk_bytes = options.max_chunk_bytes;
    rest.max_json_bytes = options.max_message_bytes;
    rest.threads = options.http_threads;
    A3D_ASSIGN_OR_RETURN(rest_server,
                         RestServer::Start(service, &http_counters, &grpc_counters, rest));
    return absl::OkStatus();
  }

  void Shutdown() {
    std::call_once(shut_down, [this] {
      // Front ends first (watches stop looping), then the service (blocked waits return),
      // then the servers, whose calls in flight can now finish.
      if (grpc_front_end) grpc_front_end->BeginShutdown();
      if (rest_server) rest_server->BeginShutdown();
      service->Shutdown();
      if (grpc_server) {
        grpc_server->Shutdown(std::chrono::system_clock::now() + kShutdownGrace);
        grpc_server->Wait();
      }
      if (rest_server) rest_server->Stop();
    });
  }
};

ApiServer::ApiServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

ApiServer::~ApiServer() { Shutdown(); }

absl::StatusOr<std::unique_ptr<ApiServer>> ApiServer::Start(Service* service, Options options) {
  if (service == nullptr) return absl::InvalidArgumentError("ApiServer::Start: no service");
  if (options.tls_cert_file.empty() != options.tls_key_file.empty()) {
    return absl::InvalidArgumentError(
        "TLS needs both --tls-cert and --tls-key (or neither, for plaintext)");
  }
  if (options.max_message_bytes <= 0 || options.max_message_bytes > (int64_t{1} << 31) - 1) {
    return absl::InvalidArgumentError(absl::StrCat(
        "max_message_bytes ", options.max_message_bytes, " is not in [1, 2^31 - 1]"));
  }
  auto impl = std::make_unique<Impl>();
  impl->service = service;
  absl::Status status = impl->StartGrpc(options);
  if (status.ok()) status = impl->StartRest(options);
  if (!status.ok()) {
    // Stop whatever did start, without shutting the caller's service down.
    if (impl->grpc_server) {
      impl->grpc_server->Shutdown(std::chrono::system_clock::now());
      impl->grpc_server->Wait();
    }
    return status;
  }
  return std::unique_ptr<ApiServer>(new ApiServer(std::move(impl)));
}

int ApiServer::grpc_port() const { return impl_->grpc_port; }

int ApiServer::http_port() const { return impl_->rest_server->port(); }

void ApiServer::Shutdown() { impl_->Shutdown(); }

}  // namespace a3d::server

#include "server/api/rest_server.h"

#include <atomic>
#include <exception>
#include <filesystem>
#include <mutex>
#include <thread>

#include <httplib.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/util/logging.h"
#include "core/util/status.h"
#include "server/api/bearer_token.h"
#include "server/api/rest_router.h"
#include "server/api/rest_routes.h"
#include "server/api/status_mapping.h"

namespace a3d::server {

namespace {

// Idle keep-alive connections hold a server thread; closing them after this long bounds
// how long Stop() waits for them.
constexpr time_t kKeepAliveSeconds = 2;
constexpr time_t kReadWriteTimeoutSeconds = 60;

void WriteError(httplib::Response& response, std::string_view code_name, int http_status,
                std::string_view message) {
  response.status = http_status;
  response.set_content(HttpErrorBody(code_name, http_status, message), "application/json");
}

void WriteError(httplib::Response& response, const absl::Status& status) {
  WriteError(response, ToStd(absl::StatusCodeToString(status.code())),
             HttpStatusFor(status.code()), ToStd(status.message()));
  if (status.code() == absl::StatusCode::kUnauthenticated) {
    response.set_header("WWW-Authenticate", "Bearer");
  }
}

absl::Status CheckReadable(const std::string& path, std::string_view what) {
  std::error_code error;
  if (!std::filesystem::is_regular_file(path, error)) {
    return absl::InvalidArgumentError(
        absl::StrCat(ToAbsl(what), " ", ToAbsl(path), ": not a readable file"));
  }
  return absl::OkStatus();
}

}  // namespace

struct RestServer::Impl {
  Service* service = nullptr;
  RequestCounters* http_counters = nullptr;
  RestServerOptions options;
  std::atomic<bool> stopping{false};
  RestRouteContext route_context;
  RestRouter router;
  std::unique_ptr<httplib::Server> server;
  std::thread thread;
  int port = 0;
  std::atomic<bool> listen_returned{false};
  std::once_flag stopped;

  absl::Status Authenticate(RestCall& call) {
    const httplib::Request& request = call.request();
    absl::StatusOr<std::string> token = BearerToken(request.has_header("Authorization"),
                                                    request.get_header_value("Authorization"));
    if (!token.ok()) return token.status();
    absl::StatusOr<Principal> principal = service->Authenticate(*token);
    if (!principal.ok()) return principal.status();
    call.set_principal(*std::move(principal));
    return absl::OkStatus();
  }

  // Every request comes through here: route, authenticate, run, map the error, count.
  void Dispatch(const httplib::Request& request, httplib::Response& response,
                const httplib::ContentReader* content_reader) {
    RestRouter::Lookup lookup = router.Find(request.method, request.path);
    if (lookup.route == nullptr) {
      if (lookup.allowed.empty()) {
        WriteError(response, "NOT_FOUND", 404,
                   absl::StrCat("no route for ", request.method, " ", request.path));
      } else {
        if (std::find(lookup.allowed.begin(), lookup.allowed.end(), "GET") != lookup.allowed.end()) {
          lookup.allowed.push_back("HEAD");
        }
        response.set_header("Allow", absl::StrJoin(lookup.allowed, ", "));
        WriteError(response, "METHOD_NOT_ALLOWED", 405,
                   absl::StrCat(request.method, " is not allowed on ", request.path,
                                " (allowed: ", absl::StrJoin(lookup.allowed, ", "), ")"));
      }
      const_cast<httplib::Request&>(request).ranges.clear();  // see below
      http_counters->Add("(no route)", std::to_string(response.status));
      return;
    }
    RestCall call(request, response, content_reader, std::move(lookup.path_args));
    absl::Status status = lookup.route->authenticated ? Authenticate(call) : absl::OkStatus();
    if (status.ok()) status = lookup.route->handler(call);
    if (!status.ok()) {
      WriteError(response, status);
      // The body may be unread: do not parse what follows it as the next request.
      if (content_reader != nullptr) response.set_header("Connection", "close");
    }
    // Only a streamed blob serves a Range (leaving the status to httplib: 206, else 200);
    // httplib would cut any other body, a JSON error included, to the requested range.
    if (response.status != -1) const_cast<httplib::Request&>(request).ranges.clear();
    const int http_status =
        response.status != -1 ? response.status : (request.ranges.empty() ? 200 : 206);
    http_counters->Add(absl::StrCat(lookup.route->method, " ", lookup.route->pattern),
                       std::to_string(http_status));
  }

  absl::Status Listen() {
    if (options.tls_cert_file.empty() != options.tls_key_file.empty()) {
      return absl::InvalidArgumentError("TLS needs both a certificate and a key file (or neither)");
    }
    if (!options.tls_cert_file.empty()) {
      A3D_RETURN_IF_ERROR(CheckReadable(options.tls_cert_file, "TLS certificate"));
      A3D_RETURN_IF_ERROR(CheckReadable(options.tls_key_file, "TLS key"));
      server = std::make_unique<httplib::SSLServer>(options.tls_cert_file.c_str(),
                                                    options.tls_key_file.c_str());
      if (!server->is_valid()) {
        return absl::InvalidArgumentError(absl::StrCat(
            "TLS certificate ", ToAbsl(options.tls_cert_file), " / key ",
            ToAbsl(options.tls_key_file), ": OpenSSL refused them (not PEM, or not a pair)"));
      }
    } else {
      server = std::make_unique<httplib::Server>();
    }
    const int threads = std::max(2, options.threads);
    server->new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
    // httplib's default also sets SO_REUSEPORT, which lets a second server bind the same
    // port and silently share its connections; a busy port must be an error instead.
    server->set_socket_options([](socket_t socket) {
      int yes = 1;
      setsockopt(socket, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof(yes));
    });
    server->set_keep_alive_timeout(kKeepAliveSeconds);
    server->set_read_timeout(kReadWriteTimeoutSeconds);
    server->set_write_timeout(kReadWriteTimeoutSeconds);
    InstallHandlers();
    if (options.port == 0) {
      port = server->bind_to_any_port(options.bind_address);
    } else {
      port = server->bind_to_port(options.bind_address, options.port) ? options.port : -1;
    }
    if (port <= 0) {
      return absl::UnavailableError(absl::StrCat("HTTP: cannot listen on ",
                                                 ToAbsl(options.bind_address), ":", options.port));
    }
    thread = std::thread([this] {
      server->listen_after_bind();
      listen_returned.store(true);
    });
    // httplib's stop() does nothing until the accept loop runs: wait for it (microseconds),
    // so that a Stop() right after Start() cannot leave the loop running forever.
    while (!server->is_running() && !listen_returned.load()) std::this_thread::yield();
    if (listen_returned.load()) {
      return absl::UnavailableError(absl::StrCat("HTTP: the server on port ", port, " stopped at once"));
    }
    return absl::OkStatus();
  }

  void InstallHandlers() {
    const auto plain = [this](const httplib::Request& request, httplib::Response& response) {
      Dispatch(request, response, nullptr);
    };
    const auto with_body = [this](const httplib::Request& request, httplib::Response& response,
                                  const httplib::ContentReader& reader) {
      Dispatch(request, response, &reader);
    };
    server->Get(".*", plain);
    server->Options(".*", plain);
    server->Post(".*", with_body);
    server->Put(".*", with_body);
    server->Patch(".*", with_body);
    server->Delete(".*", with_body);
    // httplib's own errors (a malformed request, an unparsable Range: 400/416) get the JSON
    // body too; responses that carry one already are left alone.
    server->set_error_handler(httplib::Server::HandlerWithResponse(
        [](const httplib::Request&, httplib::Response& response) {
      if (!response.body.empty() || response.content_length_ > 0) {
        return httplib::Server::HandlerResponse::Unhandled;
      }
      const int status = response.status;
      if (status == 416) {
        WriteError(response, "OUT_OF_RANGE", status, "Range header not satisfiable");
      } else if (status == 413) {
        WriteError(response, "RESOURCE_EXHAUSTED", status, "request too large");
      } else if (status < 500) {
        WriteError(response, "INVALID_ARGUMENT", status, "malformed HTTP request");
      } else {
        WriteError(response, "INTERNAL", status, "internal error");
      }
      return httplib::Server::HandlerResponse::Handled;
    }));
    server->set_exception_handler(
        [](const httplib::Request& request, httplib::Response& response, std::exception_ptr error) {
          std::string what = "unknown exception";
          try {
            std::rethrow_exception(error);
          } catch (const std::exception& e) {
            what = e.what();
          } catch (...) {
          }
          A3D_LOG_ERROR("HTTP {} {}: {}", request.method, request.path, what);
          WriteError(response, "INTERNAL", 500, absl::StrCat("internal error: ", what));
        });
  }
};

RestServer::RestServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

RestServer::~RestServer() { Stop(); }

absl::StatusOr<std::unique_ptr<RestServer>> RestServer::Start(Service* service,
                                                              RequestCounters* http_counters,
                                                              const RequestCounters* grpc_counters,
                                                              RestServerOptions options) {
  auto impl = std::make_unique<Impl>();
  impl->service = service;
  impl->http_counters = http_counters;
  impl->options = std::move(options);
  impl->route_context.service = service;
  impl->route_context.http_counters = http_counters;
  impl->route_context.grpc_counters = grpc_counters;
  impl->route_context.stopping = &impl->stopping;
  impl->route_context.max_chunk_bytes = impl->options.max_chunk_bytes;
  impl->route_context.max_json_bytes = impl->options.max_json_bytes;
  AddRestRoutes(&impl->route_context, &impl->router);
  A3D_RETURN_IF_ERROR(impl->Listen());
  return std::unique_ptr<RestServer>(new RestServer(std::move(impl)));
}

int RestServer::port() const { return impl_->port; }

void RestServer::BeginShutdown() { impl_->stopping.store(true); }

void RestServer::Stop() {
  std::call_once(impl_->stopped, [this] {
    impl_->stopping.store(true);
    if (impl_->server) impl_->server->stop();
    if (impl_->thread.joinable()) impl_->thread.join();
  });
}

}  // namespace a3d::server

// a3d-server: the Attention3D processing server. SQLite metadata and the blob store under
// --data-dir, served over gRPC and REST/JSON (docs/api.md). Prints one line to stdout once
// both listen, "a3d-server: listening grpc=HOST:PORT http=HOST:PORT" (tests read the ports
// from it when started with port 0), and shuts down cleanly on SIGINT or SIGTERM.
// Exit status: 0 after a clean shutdown, 1 on an error (the message is on stderr), 2 for a
// usage error.

#include <fcntl.h>
#include <pthread.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "absl/strings/str_cat.h"
#include "core/util/logging.h"
#include "core/util/status.h"
#include "server/api/api_server.h"
#include "server/service/service.h"

namespace {

struct Flags {
  std::filesystem::path data_dir;
  int grpc_port = 50051;
  int http_port = 8080;
  std::string bind_address = "127.0.0.1";
  std::string tls_cert_file;
  std::string tls_key_file;
  int64_t max_upload_bytes = 0;   // 0: the service's default
  std::string log_level;          // empty: A3D_LOG_LEVEL or info
};

// The bootstrap admin token, readable by its owner only (it is the key to everything).
absl::Status WriteTokenFile(const std::filesystem::path& path, const std::string& token) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  if (fd < 0) {
    return absl::PermissionDeniedError(
        absl::StrCat(a3d::ToAbsl(path.string()), ": cannot create: ", std::strerror(errno)));
  }
  const std::string text = token + "\n";
  const bool written = ::fchmod(fd, 0600) == 0 &&
                       ::write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size());
  const int saved_errno = errno;
  ::close(fd);
  if (!written) {
    return absl::DataLossError(
        absl::StrCat(a3d::ToAbsl(path.string()), ": cannot write: ", std::strerror(saved_errno)));
  }
  return absl::OkStatus();
}

std::string HostPort(const std::string& host, int port) {
  const bool ipv6 = host.find(':') != std::string::npos && host.front() != '[';
  return ipv6 ? absl::StrCat("[", a3d::ToAbsl(host), "]:", port)
              : absl::StrCat(a3d::ToAbsl(host), ":", port);
}

int Fail(const absl::Status& status) {
  std::cerr << "a3d-server: error: " << status.message() << "\n";
  return 1;
}

int Run(const Flags& flags) {
  // SIGINT and SIGTERM are taken by sigwait below: blocked here, before any thread starts,
  // so every thread inherits the mask and none of them is killed by the signal.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  std::error_code error;
  std::filesystem::create_directories(flags.data_dir, error);
  if (error) {
    return Fail(absl::InvalidArgumentError(absl::StrCat(
        "--data-dir ", a3d::ToAbsl(flags.data_dir.string()), ": cannot create: ", error.message())));
  }
  a3d::server::ServiceOptions service_options;
  service_options.data_dir = flags.data_dir;
  if (flags.max_upload_bytes > 0) service_options.max_upload_bytes = flags.max_upload_bytes;
  std::string bootstrap_token;
  absl::StatusOr<std::unique_ptr<a3d::server::Service>> service =
      a3d::server::Service::Open(service_options, &bootstrap_token);
  if (!service.ok()) return Fail(service.status());
  if (!bootstrap_token.empty()) {
    const std::filesystem::path token_file = flags.data_dir / "admin.token";
    if (absl::Status written = WriteTokenFile(token_file, bootstrap_token); !written.ok()) {
      return Fail(written);
    }
    std::cerr << "a3d-server: created admin token in " << token_file.string() << "\n";
  }

  a3d::server::ApiServer::Options api_options;
  api_options.bind_address = flags.bind_address;
  api_options.grpc_port = flags.grpc_port;
  api_options.http_port = flags.http_port;
  api_options.tls_cert_file = flags.tls_cert_file;
  api_options.tls_key_file = flags.tls_key_file;
  api_options.max_chunk_bytes = service_options.max_chunk_bytes;
  absl::StatusOr<std::unique_ptr<a3d::server::ApiServer>> api =
      a3d::server::ApiServer::Start(service->get(), api_options);
  if (!api.ok()) return Fail(api.status());
  std::cout << "a3d-server: listening grpc=" << HostPort(flags.bind_address, (*api)->grpc_port())
            << " http=" << HostPort(flags.bind_address, (*api)->http_port()) << std::endl;

  int signal_number = 0;
  sigwait(&signals, &signal_number);
  A3D_LOG_INFO("a3d-server: {} received, shutting down", strsignal(signal_number));
  (*api)->Shutdown();
  api->reset();
  service->reset();
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  a3d::InitLoggingFromEnvironment();
  Flags flags;
  CLI::App app{"a3d-server: the Attention3D processing server (gRPC + REST, see docs/api.md)"};
  app.add_option("--data-dir", flags.data_dir,
                 "Directory of the database, blobs and uploads (created if missing)")
      ->required();
  app.add_option("--grpc-port", flags.grpc_port, "gRPC port (0: any free port)")
      ->default_val(50051)
      ->check(CLI::Range(0, 65535));
  app.add_option("--http-port", flags.http_port, "REST/JSON port (0: any free port)")
      ->default_val(8080)
      ->check(CLI::Range(0, 65535));
  app.add_option("--bind", flags.bind_address, "Address to listen on (loopback by default)")
      ->default_val("127.0.0.1");
  CLI::Option* cert = app.add_option("--tls-cert", flags.tls_cert_file,
                                     "PEM certificate (chain): TLS for gRPC and HTTPS for REST")
                          ->check(CLI::ExistingFile);
  CLI::Option* key =
      app.add_option("--tls-key", flags.tls_key_file, "PEM private key of --tls-cert")
          ->check(CLI::ExistingFile);
  cert->needs(key);
  key->needs(cert);
  app.add_option("--max-upload-bytes", flags.max_upload_bytes,
                 "Largest blob accepted, in bytes (default 8 GiB)")
      ->check(CLI::PositiveNumber);
  app.add_option("--log-level", flags.log_level, "debug, info, warn, error or off (default info)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  if (!flags.log_level.empty()) {
    a3d::LogLevel level;
    if (!a3d::ParseLogLevel(flags.log_level, &level)) {
      std::cerr << "a3d-server: error: --log-level " << flags.log_level
                << " is not one of debug, info, warn, error, off\n";
      return 2;
    }
    a3d::SetLogLevel(level);
  }
  return Run(flags);
}

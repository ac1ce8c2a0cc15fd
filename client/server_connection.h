#pragma once
// What every `a3d` server command shares: where the server is and which token to send
// (flags, then environment), the gRPC stubs, the output streams, and how a failed command
// is reported ("a3d <cmd>: error: <message>", exit 1; usage mistakes exit 2).

#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <ostream>
#include <string>

#include <google/protobuf/message.h>
#include <grpcpp/grpcpp.h>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "attention3d/v1/access.grpc.pb.h"
#include "attention3d/v1/analytics.grpc.pb.h"
#include "attention3d/v1/blobs.grpc.pb.h"
#include "attention3d/v1/jobs.grpc.pb.h"
#include "attention3d/v1/rois.grpc.pb.h"
#include "attention3d/v1/studies.grpc.pb.h"
#include "core/util/status.h"
#include "proto/rpc/blob_transfer.h"
#include "proto/rpc/channel.h"

namespace a3d::client {

namespace pb = ::attention3d::v1;

inline constexpr char kDefaultServerAddress[] = "127.0.0.1:50051";

// The global options as given on the command line (empty: not given).
struct ConnectionFlags {
  std::string server;
  std::string token;
  std::string token_file;
  std::string tls_ca_file;
};

// Looks up an environment variable; nullopt when unset. Tests pass their own.
using GetEnvFn = std::function<std::optional<std::string>(const std::string& name)>;
GetEnvFn ProcessEnvironment();

// Server: --server, else A3D_SERVER, else 127.0.0.1:50051. Token: --token, else the file
// named by --token-file, else A3D_TOKEN, else the file named by A3D_TOKEN_FILE, else none
// (the server then answers UNAUTHENTICATED). Token files may end in a newline.
absl::StatusOr<rpc::ChannelOptions> ResolveConnection(const ConnectionFlags& flags, const GetEnvFn& getenv);

class ServerConnection {
 public:
  static absl::StatusOr<std::unique_ptr<ServerConnection>> Open(const rpc::ChannelOptions& options);

  const std::string& address() const { return options_.address; }
  pb::StudyService::Stub& studies() { return *studies_; }
  pb::BlobService::Stub& blobs() { return *blobs_; }
  pb::JobService::Stub& jobs() { return *jobs_; }
  pb::AccessService::Stub& access() { return *access_; }
  pb::AnalyticsService::Stub& analytics() { return *analytics_; }
  pb::RoiService::Stub& rois() { return *rois_; }

  // Adds the token and, for unary calls, a deadline (streams get none).
  void Prepare(grpc::ClientContext* context, bool unary = true) const;
  // For blob transfers; `progress` may be empty.
  rpc::TransferOptions Transfer(std::function<void(int64_t, int64_t)> progress) const;

 private:
  explicit ServerConnection(rpc::ChannelOptions options, std::shared_ptr<grpc::Channel> channel);

  rpc::ChannelOptions options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<pb::StudyService::Stub> studies_;
  std::unique_ptr<pb::BlobService::Stub> blobs_;
  std::unique_ptr<pb::JobService::Stub> jobs_;
  std::unique_ptr<pb::AccessService::Stub> access_;
  std::unique_ptr<pb::AnalyticsService::Stub> analytics_;
  std::unique_ptr<pb::RoiService::Stub> rois_;
};

inline constexpr std::chrono::milliseconds kUnaryTimeout{60'000};

// What a command runs against and writes to. `server` is not owned.
struct CommandContext {
  ServerConnection* server = nullptr;
  std::ostream* out = nullptr;   // results (tables, ids, JSON)
  std::ostream* err = nullptr;   // progress bars and notes
  bool err_is_tty = false;       // redraw progress bars in place
  bool json = false;             // print protobuf's JSON mapping instead of tables

  std::ostream& Out() const { return *out; }
  std::ostream& Err() const { return *err; }
};

// One unary RPC with the context prepared: Unary(ctx, ctx.server->studies(),
// &pb::StudyService::Stub::GetStudy, request).
template <typename Stub, typename Request, typename Response>
absl::StatusOr<Response> Unary(const CommandContext& ctx, Stub& stub,
                               grpc::Status (Stub::*method)(grpc::ClientContext*, const Request&, Response*),
                               const Request& request) {
  grpc::ClientContext context;
  ctx.server->Prepare(&context);
  Response response;
  A3D_RETURN_IF_ERROR(rpc::FromGrpc((stub.*method)(&context, request, &response)));
  return response;
}

// protobuf's JSON mapping (the REST API's), indented, with default values printed, ending
// in one '\n'.
std::string ToJson(const google::protobuf::Message& message);
void PrintJson(const CommandContext& ctx, const google::protobuf::Message& message);

// The message printed for a failed command, ending in '\n': "a3d <command>: error: <msg>",
// plus a hint line for UNAUTHENTICATED (how to pass a token), PERMISSION_DENIED (whoami),
// and UNAVAILABLE (the address that did not answer).
std::string ErrorText(std::string_view command, const absl::Status& status, std::string_view server_address);
// 0 for OK, 2 for a usage error, 1 otherwise.
int ExitCodeFor(const absl::Status& status);

}  // namespace a3d::client

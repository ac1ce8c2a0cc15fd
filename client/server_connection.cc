#include "client/server_connection.h"

#include <google/protobuf/util/json_util.h>

#include <cstdlib>
#include <fstream>
#include <sstream>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "client/cli_args.h"

namespace a3d::client {

namespace {

absl::StatusOr<std::string> ReadTokenFile(const std::string& path, std::string_view source) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("token file ", path, " (", ToAbsl(source), "): cannot open"));
  std::ostringstream text;
  text << in.rdbuf();
  const std::string token(absl::StripAsciiWhitespace(text.str()));
  if (token.empty()) return absl::InvalidArgumentError(absl::StrCat("token file ", path, " (", ToAbsl(source), ") is empty"));
  return token;
}

}  // namespace

GetEnvFn ProcessEnvironment() {
  return [](const std::string& name) -> std::optional<std::string> {
    const char* value = std::getenv(name.c_str());
    if (value == nullptr || *value == '\0') return std::nullopt;
    return std::string(value);
  };
}

absl::StatusOr<rpc::ChannelOptions> ResolveConnection(const ConnectionFlags& flags, const GetEnvFn& getenv) {
  rpc::ChannelOptions options;
  if (!flags.server.empty()) {
    options.address = flags.server;
  } else {
    options.address = getenv("A3D_SERVER").value_or(kDefaultServerAddress);
  }
  options.tls_ca_file = flags.tls_ca_file;
  if (!flags.token.empty()) {
    options.token = flags.token;
  } else if (!flags.token_file.empty()) {
    A3D_ASSIGN_OR_RETURN(options.token, ReadTokenFile(flags.token_file, "--token-file"));
  } else if (std::optional<std::string> token = getenv("A3D_TOKEN")) {
    options.token = *token;
  } else if (std::optional<std::string> file = getenv("A3D_TOKEN_FILE")) {
    A3D_ASSIGN_OR_RETURN(options.token, ReadTokenFile(*file, "A3D_TOKEN_FILE"));
  }
  return options;
}

ServerConnection::ServerConnection(rpc::ChannelOptions options, std::shared_ptr<grpc::Channel> channel)
    : options_(std::move(options)),
      channel_(std::move(channel)),
      studies_(pb::StudyService::NewStub(channel_)),
      blobs_(pb::BlobService::NewStub(channel_)),
      jobs_(pb::JobService::NewStub(channel_)),
      access_(pb::AccessService::NewStub(channel_)),
      analytics_(pb::AnalyticsService::NewStub(channel_)),
      rois_(pb::RoiService::NewStub(channel_)) {}

absl::StatusOr<std::unique_ptr<ServerConnection>> ServerConnection::Open(const rpc::ChannelOptions& options) {
  A3D_ASSIGN_OR_RETURN(std::shared_ptr<grpc::Channel> channel, rpc::MakeChannel(options));
  return std::unique_ptr<ServerConnection>(new ServerConnection(options, std::move(channel)));
}

void ServerConnection::Prepare(grpc::ClientContext* context, bool unary) const {
  rpc::PrepareContext(context, options_.token, unary ? kUnaryTimeout : std::chrono::milliseconds(0));
}

rpc::TransferOptions ServerConnection::Transfer(std::function<void(int64_t, int64_t)> progress) const {
  rpc::TransferOptions transfer;
  transfer.token = options_.token;
  transfer.progress = std::move(progress);
  return transfer;
}

std::string ToJson(const google::protobuf::Message& message) {
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = true;
  options.always_print_primitive_fields = true;
  std::string json;
  // Printing a well-formed message cannot fail (the API has no Any fields).
  (void)google::protobuf::util::MessageToJsonString(message, &json, options);
  if (json.empty() || json.back() != '\n') json += '\n';
  return json;
}

void PrintJson(const CommandContext& ctx, const google::protobuf::Message& message) {
  ctx.Out() << ToJson(message) << std::flush;
}

std::string ErrorText(std::string_view command, const absl::Status& status, std::string_view server_address) {
  std::string text = absl::StrCat("a3d ", ToAbsl(command), ": error: ", std::string(status.message()), "\n");
  switch (status.code()) {
    case absl::StatusCode::kUnauthenticated:
      absl::StrAppend(&text, "  hint: pass an API token with --token T or --token-file F, or set A3D_TOKEN or "
                             "A3D_TOKEN_FILE (a3d-server writes an admin token to DATA_DIR/admin.token on its first start)\n");
      break;
    case absl::StatusCode::kPermissionDenied:
      absl::StrAppend(&text, "  hint: the token's role or studies do not allow this; `a3d whoami` shows them\n");
      break;
    case absl::StatusCode::kUnavailable:
      absl::StrAppend(&text, "  hint: no answer from the server at ", ToAbsl(server_address),
                      "; is a3d-server running there? (set the address with --server or A3D_SERVER)\n");
      break;
    default:
      break;
  }
  return text;
}

int ExitCodeFor(const absl::Status& status) {
  if (status.ok()) return 0;
  return IsUsageError(status) ? 2 : 1;
}

}  // namespace a3d::client

// `a3d whoami` and `a3d token create|list|revoke` (AccessService).
#include <fmt/format.h>

#include "absl/strings/str_join.h"
#include "client/cli_args.h"
#include "client/cli_text.h"
#include "client/command_helpers.h"
#include "client/server_commands.h"

namespace a3d::client {

namespace {

std::string StudiesText(const pb::TokenInfo& token) {
  if (token.study_ids().empty()) return "all";
  std::vector<int64_t> ids;
  for (const pb::StudyId& id : token.study_ids()) ids.push_back(id.value());
  return absl::StrJoin(ids, ",");
}

}  // namespace

absl::Status WhoAmI(const CommandContext& ctx) {
  A3D_ASSIGN_OR_RETURN(pb::TokenInfo token,
                       Unary(ctx, ctx.server->access(), &pb::AccessService::Stub::WhoAmI, pb::WhoAmIRequest()));
  if (ctx.json) {
    PrintJson(ctx, token);
    return absl::OkStatus();
  }
  FieldList fields;
  fields.Add("server", ctx.server->address());
  fields.Add("token", fmt::format("{} ({})", token.name(), token.id().value()));
  fields.Add("role", RoleName(token.role()));
  fields.Add("studies", StudiesText(token));
  fields.Add("created", FormatUnixNs(token.created_unix_ns()));
  ctx.Out() << fields.Render();
  return absl::OkStatus();
}

absl::Status TokenCreate(const CommandContext& ctx, const TokenCreateArgs& args) {
  pb::CreateTokenRequest request;
  request.set_name(args.name);
  A3D_ASSIGN_OR_RETURN(pb::Role role, ParseRole(args.role));
  request.set_role(role);
  for (int64_t study_id : args.study_ids) *request.add_study_ids() = MakeId<pb::StudyId>(study_id);
  A3D_ASSIGN_OR_RETURN(pb::CreateTokenResponse response,
                       Unary(ctx, ctx.server->access(), &pb::AccessService::Stub::CreateToken, request));
  if (ctx.json) {
    PrintJson(ctx, response);
  } else {
    ctx.Out() << fmt::format("created token {} '{}': role {}, studies {}\n", response.info().id().value(),
                             response.info().name(), RoleName(response.info().role()), StudiesText(response.info()))
              << fmt::format("secret: {}\n", response.token());
  }
  ctx.Err() << "note: the secret is shown only now (the server keeps only its hash); store it, e.g. in a file "
               "for --token-file or A3D_TOKEN_FILE\n";
  return absl::OkStatus();
}

absl::Status TokenList(const CommandContext& ctx) {
  A3D_ASSIGN_OR_RETURN(pb::ListTokensResponse response, Unary(ctx, ctx.server->access(),
                                                              &pb::AccessService::Stub::ListTokens, pb::ListTokensRequest()));
  if (ctx.json) {
    PrintJson(ctx, response);
    return absl::OkStatus();
  }
  Table table({{"ID", Table::Align::kRight}, {"NAME"}, {"ROLE"}, {"STUDIES"}, {"CREATED"}, {"REVOKED"}});
  for (const pb::TokenInfo& token : response.tokens()) {
    table.AddRow({std::to_string(token.id().value()), token.name(), RoleName(token.role()), StudiesText(token),
                  FormatUnixNs(token.created_unix_ns()), token.revoked() ? "yes" : "no"});
  }
  ctx.Out() << table.Render();
  return absl::OkStatus();
}

absl::Status TokenRevoke(const CommandContext& ctx, int64_t token_id) {
  pb::RevokeTokenRequest request;
  *request.mutable_id() = MakeId<pb::TokenId>(token_id);
  A3D_ASSIGN_OR_RETURN(pb::TokenInfo token,
                       Unary(ctx, ctx.server->access(), &pb::AccessService::Stub::RevokeToken, request));
  if (ctx.json) {
    PrintJson(ctx, token);
  } else {
    ctx.Out() << fmt::format("revoked token {} '{}' ({})\n", token.id().value(), token.name(), RoleName(token.role()));
  }
  return absl::OkStatus();
}

}  // namespace a3d::client

#include "client/cli_args.h"

#include <google/protobuf/util/json_util.h>

#include "absl/strings/cord.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/util/status.h"

namespace a3d::client {

namespace {

constexpr char kUsagePayloadUrl[] = "type.attention3d/a3d.cli.usage";

}  // namespace

absl::Status UsageError(std::string_view message) {
  absl::Status status = absl::InvalidArgumentError(ToAbsl(message));
  status.SetPayload(kUsagePayloadUrl, absl::Cord("1"));
  return status;
}

bool IsUsageError(const absl::Status& status) { return status.GetPayload(kUsagePayloadUrl).has_value(); }

absl::StatusOr<google::protobuf::Struct> ParseParams(const std::vector<std::string>& params) {
  google::protobuf::Struct result;
  for (const std::string& param : params) {
    const size_t equals = param.find('=');
    if (equals == std::string::npos || equals == 0) {
      return UsageError(absl::StrCat("--param '", param, "': want KEY=VALUE"));
    }
    const std::string key = param.substr(0, equals);
    const std::string text = param.substr(equals + 1);
    if (result.fields().count(key)) return UsageError(absl::StrCat("--param: key '", key, "' given twice"));
    google::protobuf::Value value;
    if (text.empty() || !google::protobuf::util::JsonStringToMessage(text, &value).ok()) {
      value.Clear();
      value.set_string_value(text);
    }
    (*result.mutable_fields())[key] = std::move(value);
  }
  return result;
}

const std::vector<std::string>& JobStateNames() {
  static const std::vector<std::string> kNames = {"queued", "leased", "succeeded", "failed", "cancelled"};
  return kNames;
}

absl::StatusOr<pb::JobState> ParseJobState(std::string_view name) {
  static const pb::JobState kStates[] = {pb::JOB_STATE_QUEUED, pb::JOB_STATE_LEASED, pb::JOB_STATE_SUCCEEDED,
                                         pb::JOB_STATE_FAILED, pb::JOB_STATE_CANCELLED};
  for (size_t i = 0; i < JobStateNames().size(); ++i) {
    if (JobStateNames()[i] == name) return kStates[i];
  }
  return UsageError(absl::StrCat("unknown job state '", ToAbsl(name), "' (want one of ",
                                 absl::StrJoin(JobStateNames(), ", "), ")"));
}

std::string JobStateName(pb::JobState state) {
  switch (state) {
    case pb::JOB_STATE_QUEUED: return "queued";
    case pb::JOB_STATE_LEASED: return "leased";
    case pb::JOB_STATE_SUCCEEDED: return "succeeded";
    case pb::JOB_STATE_FAILED: return "failed";
    case pb::JOB_STATE_CANCELLED: return "cancelled";
    default: return absl::StrCat("unknown(", static_cast<int>(state), ")");
  }
}

const std::vector<std::string>& RoleNames() {
  static const std::vector<std::string> kNames = {"admin", "capture", "analyst", "worker"};
  return kNames;
}

absl::StatusOr<pb::Role> ParseRole(std::string_view name) {
  static const pb::Role kRoles[] = {pb::ROLE_ADMIN, pb::ROLE_CAPTURE, pb::ROLE_ANALYST, pb::ROLE_WORKER};
  for (size_t i = 0; i < RoleNames().size(); ++i) {
    if (RoleNames()[i] == name) return kRoles[i];
  }
  return UsageError(absl::StrCat("unknown role '", ToAbsl(name), "' (want one of ", absl::StrJoin(RoleNames(), ", "), ")"));
}

std::string RoleName(pb::Role role) {
  switch (role) {
    case pb::ROLE_ADMIN: return "admin";
    case pb::ROLE_CAPTURE: return "capture";
    case pb::ROLE_ANALYST: return "analyst";
    case pb::ROLE_WORKER: return "worker";
    default: return absl::StrCat("unknown(", static_cast<int>(role), ")");
  }
}

}  // namespace a3d::client

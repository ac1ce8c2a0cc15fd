#pragma once
// Parsing of the `a3d` server commands' arguments that CLI11 cannot check by itself
// (job parameters, enum names), and the usage-error marker that makes a command
// exit with status 2 instead of 1.

#include <string>
#include <string_view>
#include <vector>

#include <google/protobuf/struct.pb.h>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "attention3d/v1/access.pb.h"
#include "attention3d/v1/jobs.pb.h"

namespace a3d::client {

namespace pb = ::attention3d::v1;

// An InvalidArgument status marked as a mistake in the command line (exit status 2).
absl::Status UsageError(std::string_view message);
bool IsUsageError(const absl::Status& status);

// `--param KEY=VALUE` (repeatable) into a Struct. VALUE is read as JSON when it parses as
// JSON (12, 0.5, true, null, [1,2], {"a":1}, "quoted") and as a plain string otherwise.
// Keys are non-empty and unique.
absl::StatusOr<google::protobuf::Struct> ParseParams(const std::vector<std::string>& params);

// Lower-case names used on the command line and in tables: "queued", "leased",
// "succeeded", "failed", "cancelled".
const std::vector<std::string>& JobStateNames();
absl::StatusOr<pb::JobState> ParseJobState(std::string_view name);
std::string JobStateName(pb::JobState state);

// "admin", "capture", "analyst", "worker".
const std::vector<std::string>& RoleNames();
absl::StatusOr<pb::Role> ParseRole(std::string_view name);
std::string RoleName(pb::Role role);

}  // namespace a3d::client

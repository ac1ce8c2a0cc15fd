#pragma once
// Internal to the server commands' .cc files: small conversions and formatting shared by
// several nouns.

#include <cstdint>
#include <string>
#include <vector>

#include <google/protobuf/struct.pb.h>

#include "absl/status/statusor.h"
#include "attention3d/v1/common.pb.h"
#include "attention3d/v1/studies.pb.h"
#include "client/server_connection.h"

namespace a3d::client {

// A typed id message (pb::StudyId, pb::JobId, ...) holding `value`.
template <typename IdMessage>
IdMessage MakeId(int64_t value) {
  IdMessage id;
  id.set_value(value);
  return id;
}

// "17", or "-" for 0 (an unset id).
std::string IdText(int64_t value);
// "scan 3", "recording 4", "study 1", or "-".
std::string SubjectText(const pb::JobSubject& subject);
// Compact JSON of a Struct ("{}" when empty).
std::string StructJson(const google::protobuf::Struct& value);
// The first 12 hex digits of a blob's SHA-256 (enough to tell blobs apart in a table).
std::string ShortSha(const std::string& sha256);
// "opencv 1088x1080 fx=766.1 fy=766.0 cx=544.1 cy=540.2", or "-" when unset.
std::string CameraText(const pb::CameraModel& camera);
// "registered", "ready", "invalid".
std::string CaptureStateName(pb::CaptureState state);

// Every study the token may see (all pages of ListStudies).
absl::StatusOr<pb::ListStudiesResponse> ListAllStudies(const CommandContext& ctx);
// Fails fast (NotFound, PermissionDenied, Unavailable) before a long upload starts.
absl::StatusOr<pb::Study> GetStudy(const CommandContext& ctx, int64_t study_id);

}  // namespace a3d::client

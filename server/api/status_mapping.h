#pragma once
// The one place each front end turns an absl::Status of the service layer into its own
// error: gRPC through a3d::rpc::ToGrpc (the codes share numbering and meaning), HTTP through
// HttpStatusFor and the JSON error body below. docs/api.md has the table.

#include <string>
#include <string_view>

#include <grpcpp/grpcpp.h>

#include "absl/status/status.h"

namespace a3d::server {

// HTTP status for an absl status code:
//   OK 200, INVALID_ARGUMENT/OUT_OF_RANGE 400, UNAUTHENTICATED 401, PERMISSION_DENIED 403,
//   NOT_FOUND 404, ALREADY_EXISTS/ABORTED/FAILED_PRECONDITION 409, RESOURCE_EXHAUSTED 413,
//   DATA_LOSS 422, CANCELLED 499, UNIMPLEMENTED 501, UNAVAILABLE 503, DEADLINE_EXCEEDED 504,
//   anything else (UNKNOWN, INTERNAL) 500.
// FAILED_PRECONDITION is 409, not 412: the precondition is the resource's state (an upload's
// committed_bytes, a job that already finished), and 412 is reserved in HTTP for the
// conditional headers (If-Match, ...) this API does not use.
int HttpStatusFor(absl::StatusCode code);

// {"error": {"code": "NOT_FOUND", "httpStatus": 404, "message": "..."}}
std::string HttpErrorBody(std::string_view code_name, int http_status, std::string_view message);
// The body for `status` (not OK), with HttpStatusFor's status.
std::string HttpErrorBody(const absl::Status& status);

// gRPC status for `status`: a3d::rpc::ToGrpc, named here so both front ends' mappings are in
// one header.
grpc::Status GrpcStatusFor(const absl::Status& status);

}  // namespace a3d::server

#include "server/api/status_mapping.h"

#include <nlohmann/json.hpp>

#include "proto/rpc/channel.h"

namespace a3d::server {

int HttpStatusFor(absl::StatusCode code) {
  switch (code) {
    case absl::StatusCode::kOk:
      return 200;
    case absl::StatusCode::kInvalidArgument:
    case absl::StatusCode::kOutOfRange:
      return 400;
    case absl::StatusCode::kUnauthenticated:
      return 401;
    case absl::StatusCode::kPermissionDenied:
      return 403;
    case absl::StatusCode::kNotFound:
      return 404;
    case absl::StatusCode::kAlreadyExists:
    case absl::StatusCode::kAborted:
    case absl::StatusCode::kFailedPrecondition:
      return 409;
    case absl::StatusCode::kResourceExhausted:
      return 413;
    case absl::StatusCode::kDataLoss:
      return 422;
    case absl::StatusCode::kCancelled:
      return 499;  // "client closed request" (nginx, Google APIs)
    case absl::StatusCode::kUnimplemented:
      return 501;
    case absl::StatusCode::kUnavailable:
      return 503;
    case absl::StatusCode::kDeadlineExceeded:
      return 504;
    default:
      return 500;
  }
}

std::string HttpErrorBody(std::string_view code_name, int http_status, std::string_view message) {
  nlohmann::json body;
  body["error"]["code"] = std::string(code_name);
  body["error"]["httpStatus"] = http_status;
  // Replacement instead of an exception for a message with invalid UTF-8 (e.g. a file name).
  body["error"]["message"] = std::string(message);
  return body.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

std::string HttpErrorBody(const absl::Status& status) {
  return HttpErrorBody(std::string(absl::StatusCodeToString(status.code())),
                       HttpStatusFor(status.code()), std::string(status.message()));
}

grpc::Status GrpcStatusFor(const absl::Status& status) { return a3d::rpc::ToGrpc(status); }

}  // namespace a3d::server

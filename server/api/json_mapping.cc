#include "server/api/json_mapping.h"

#include <google/protobuf/util/json_util.h>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "core/util/status.h"

namespace a3d::server {

absl::Status ParseRestJson(std::string_view body, google::protobuf::Message* message) {
  message->Clear();
  if (absl::StripAsciiWhitespace(ToAbsl(body)).empty()) return absl::OkStatus();
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = false;
  const auto status = google::protobuf::util::JsonStringToMessage(
      google::protobuf::StringPiece(body.data(), body.size()), message, options);
  if (status.ok()) return absl::OkStatus();
  // protobuf's message names the field ("bogusField: Cannot find field."); say which message.
  return absl::InvalidArgumentError(absl::StrCat("request body is not a valid ",
                                                 message->GetDescriptor()->full_name(), ": ",
                                                 ToAbsl(std::string(status.message()))));
}

std::string ToRestJson(const google::protobuf::Message& message) {
  google::protobuf::util::JsonPrintOptions options;
  options.always_print_primitive_fields = true;
  std::string json;
  // Printing a well-formed message cannot fail (no Any fields in this API).
  (void)google::protobuf::util::MessageToJsonString(message, &json, options);
  return json;
}

}  // namespace a3d::server

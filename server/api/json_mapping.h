#pragma once
// Protobuf's JSON mapping for the REST front end: the same messages as gRPC, so there is one
// schema. Fields print in lowerCamelCase with defaults included; 64-bit integers print as
// JSON strings (the mapping's rule) and parse from strings or numbers; enums by name.

#include <string>
#include <string_view>

#include <google/protobuf/message.h>

#include "absl/status/status.h"

namespace a3d::server {

// Parses a request body into `message`. An empty body is the empty message. Unknown fields
// are refused (InvalidArgument naming the field), so a misspelt field is never silently
// ignored.
absl::Status ParseRestJson(std::string_view body, google::protobuf::Message* message);

// The message as one line of JSON.
std::string ToRestJson(const google::protobuf::Message& message);

}  // namespace a3d::server

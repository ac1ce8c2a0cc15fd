#include "server/api/rest_router.h"

#include <algorithm>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/util/status.h"
#include "server/api/json_mapping.h"

namespace a3d::server {

namespace {

// "/v1/tokens/{id}:revoke" -> "/v1/tokens/([^/:]+):revoke", other characters escaped.
std::regex PatternRegex(std::string_view pattern) {
  std::string regex;
  for (size_t i = 0; i < pattern.size(); ++i) {
    const char c = pattern[i];
    if (c == '{') {
      const size_t close = pattern.find('}', i);
      regex += "([^/:]+)";
      i = close;
    } else if (std::string_view(".^$|()[]*+?\\").find(c) != std::string_view::npos) {
      regex.push_back('\\');
      regex.push_back(c);
    } else {
      regex.push_back(c);
    }
  }
  return std::regex(regex);
}

}  // namespace

absl::StatusOr<int64_t> RestCall::PathId(size_t index) const {
  const std::string& text = PathArg(index);
  int64_t id = 0;
  if (!absl::SimpleAtoi(text, &id) || id <= 0) {
    return absl::InvalidArgumentError(absl::StrCat("path ", ToAbsl(request_.path), ": '",
                                                   ToAbsl(text),
                                                   "' is not an id (a positive integer)"));
  }
  return id;
}

absl::Status RestCall::CheckQuery(std::initializer_list<std::string_view> allowed) const {
  for (const auto& [name, value] : request_.params) {
    if (std::find(allowed.begin(), allowed.end(), name) != allowed.end()) continue;
    std::vector<std::string> names(allowed.begin(), allowed.end());
    return absl::InvalidArgumentError(absl::StrCat(
        "unknown query parameter '", ToAbsl(name), "' for ", ToAbsl(request_.method), " ",
        ToAbsl(request_.path), names.empty() ? " (it takes none)" : " (allowed: ",
        absl::StrJoin(names, ", "), names.empty() ? "" : ")"));
  }
  return absl::OkStatus();
}

std::optional<std::string> RestCall::Query(std::string_view name) const {
  const std::string key(name);
  if (!request_.has_param(key)) return std::nullopt;
  return request_.get_param_value(key);
}

absl::StatusOr<std::optional<int64_t>> RestCall::QueryInt(std::string_view name) const {
  std::optional<std::string> text = Query(name);
  if (!text) return std::optional<int64_t>();
  int64_t value = 0;
  if (!absl::SimpleAtoi(*text, &value)) {
    return absl::InvalidArgumentError(absl::StrCat("query parameter ", ToAbsl(name), "='",
                                                   ToAbsl(*text), "' is not an integer"));
  }
  return std::optional<int64_t>(value);
}

absl::StatusOr<std::string> RestCall::ReadBody(int64_t max_bytes) {
  std::string body;
  absl::Status status = StreamBody([&](std::string_view piece) {
    if (static_cast<int64_t>(body.size() + piece.size()) > max_bytes) {
      return absl::ResourceExhaustedError(absl::StrCat(
          ToAbsl(request_.method), " ", ToAbsl(request_.path), ": request body exceeds ",
          max_bytes, " bytes"));
    }
    body.append(piece);
    return absl::OkStatus();
  });
  if (!status.ok()) return status;
  return body;
}

absl::Status RestCall::StreamBody(const std::function<absl::Status(std::string_view)>& receiver) {
  if (content_reader_ == nullptr) {
    if (!request_.body.empty()) return receiver(request_.body);
    return absl::OkStatus();
  }
  absl::Status status;
  const bool complete = (*content_reader_)([&](const char* data, size_t size) {
    status = receiver(std::string_view(data, size));
    return status.ok();
  });
  if (!status.ok()) return status;
  if (!complete) {
    return absl::InvalidArgumentError(absl::StrCat(ToAbsl(request_.method), " ",
                                                   ToAbsl(request_.path),
                                                   ": the request body ended early"));
  }
  return absl::OkStatus();
}

void RestCall::ReplyJson(const google::protobuf::Message& message, int http_status) {
  response_.status = http_status;
  response_.set_content(ToRestJson(message), "application/json");
}

void RestRouter::Add(std::string method, std::string pattern, RouteHandler handler,
                     bool authenticated) {
  Route route;
  route.regex = PatternRegex(pattern);
  route.method = std::move(method);
  route.pattern = std::move(pattern);
  route.authenticated = authenticated;
  route.handler = std::move(handler);
  routes_.push_back(std::move(route));
}

RestRouter::Lookup RestRouter::Find(std::string_view method, const std::string& path) const {
  const std::string_view wanted = method == "HEAD" ? std::string_view("GET") : method;
  Lookup lookup;
  std::smatch match;
  for (const Route& route : routes_) {
    if (!std::regex_match(path, match, route.regex)) continue;
    if (route.method != wanted) {
      if (std::find(lookup.allowed.begin(), lookup.allowed.end(), route.method) ==
          lookup.allowed.end()) {
        lookup.allowed.push_back(route.method);
      }
      continue;
    }
    lookup.route = &route;
    for (size_t i = 1; i < match.size(); ++i) lookup.path_args.push_back(match[i].str());
    return lookup;
  }
  return lookup;
}

}  // namespace a3d::server

#pragma once
// Routing for the REST front end. cpp-httplib routes by method first and answers 404 for
// a path served under another method, so the front end registers one catch-all handler per
// method and routes itself here: 404 for an unknown path, 405 (with Allow) for a known path
// under the wrong method.

#include <cstdint>
#include <functional>
#include <initializer_list>
#include <optional>
#include <regex>
#include <string>
#include <string_view>
#include <vector>

#include <httplib.h>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "server/service/service.h"

namespace a3d::server {

// One HTTP exchange as a route handler sees it.
class RestCall {
 public:
  // `content_reader` is null for methods without a body (GET, HEAD).
  RestCall(const httplib::Request& request, httplib::Response& response,
           const httplib::ContentReader* content_reader, std::vector<std::string> path_args)
      : request_(request),
        response_(response),
        content_reader_(content_reader),
        path_args_(std::move(path_args)) {}

  const httplib::Request& request() const { return request_; }
  httplib::Response& response() { return response_; }
  const Principal& principal() const { return principal_; }
  void set_principal(Principal principal) { principal_ = std::move(principal); }

  // The index-th {placeholder} of the route's path.
  const std::string& PathArg(size_t index) const { return path_args_.at(index); }
  // The same as a server-assigned id (a positive integer); InvalidArgument otherwise.
  absl::StatusOr<int64_t> PathId(size_t index) const;

  // InvalidArgument naming the first query parameter not in `allowed`.
  absl::Status CheckQuery(std::initializer_list<std::string_view> allowed) const;
  std::optional<std::string> Query(std::string_view name) const;
  // An integer query parameter; nullopt when absent, InvalidArgument when not an integer.
  absl::StatusOr<std::optional<int64_t>> QueryInt(std::string_view name) const;

  // The whole request body; ResourceExhausted when it is longer than `max_bytes`.
  absl::StatusOr<std::string> ReadBody(int64_t max_bytes);
  // Passes the body to `receiver` piece by piece as it arrives; stops at the first error.
  absl::Status StreamBody(const std::function<absl::Status(std::string_view)>& receiver);

  // A 200 (or `http_status`) response with the message as JSON.
  void ReplyJson(const google::protobuf::Message& message, int http_status = 200);

 private:
  const httplib::Request& request_;
  httplib::Response& response_;
  const httplib::ContentReader* content_reader_;
  std::vector<std::string> path_args_;
  Principal principal_;
};

using RouteHandler = std::function<absl::Status(RestCall&)>;

struct Route {
  std::string method;   // GET, POST, PUT (HEAD is served by GET routes)
  std::string pattern;  // "/v1/studies/{id}/scans": the metrics label and the docs' name
  bool authenticated = true;
  RouteHandler handler;
  std::regex regex;     // from pattern: each {name} matches one segment up to '/' or ':'
};

class RestRouter {
 public:
  void Add(std::string method, std::string pattern, RouteHandler handler,
           bool authenticated = true);

  struct Lookup {
    const Route* route = nullptr;         // set when found
    std::vector<std::string> path_args;   // the placeholders' values
    std::vector<std::string> allowed;     // methods of routes matching the path otherwise
  };
  // The route for `method` (HEAD looks up GET) and `path`.
  Lookup Find(std::string_view method, const std::string& path) const;

 private:
  std::vector<Route> routes_;
};

}  // namespace a3d::server

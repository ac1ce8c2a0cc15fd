#pragma once
// Request counters the front ends keep themselves (per HTTP route and status, per gRPC
// method and code) and the Prometheus text of GET /metrics.

#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <string_view>
#include <utility>

#include "server/service/service.h"

namespace a3d::server {

// Thread-safe counts keyed by (what, outcome), e.g. ("GET /v1/studies/{id}", "404").
class RequestCounters {
 public:
  void Add(std::string_view what, std::string_view outcome);
  std::map<std::pair<std::string, std::string>, int64_t> Snapshot() const;

 private:
  mutable std::mutex mutex_;
  std::map<std::pair<std::string, std::string>, int64_t> counts_;
};

// Prometheus text exposition format 0.0.4: the service's gauges and counters, then
// a3d_http_requests_total{route,status} and a3d_grpc_requests_total{method,code}.
std::string RenderMetrics(const ServiceMetrics& service, const RequestCounters& http,
                          const RequestCounters& grpc);

}  // namespace a3d::server

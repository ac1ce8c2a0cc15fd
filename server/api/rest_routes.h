#pragma once
// The REST route table: every /v1/... route, /healthz and /metrics (docs/api.md).

#include <atomic>
#include <cstdint>

#include "server/api/request_metrics.h"
#include "server/api/rest_router.h"
#include "server/service/service.h"

namespace a3d::server {

struct RestRouteContext {
  Service* service = nullptr;
  const RequestCounters* http_counters = nullptr;
  const RequestCounters* grpc_counters = nullptr;
  const std::atomic<bool>* stopping = nullptr;   // set at shutdown: job watches end
  int64_t max_chunk_bytes = int64_t{4} << 20;
  int64_t max_json_bytes = int64_t{16} << 20;
};

// Adds every route to `router`; `context` (and what it points to) must outlive the router.
void AddRestRoutes(const RestRouteContext* context, RestRouter* router);

}  // namespace a3d::server

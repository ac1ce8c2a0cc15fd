#pragma once
// The gRPC front end: StudyService, BlobService, JobService, WorkerService, CaptureService,
// AccessService and AnalyticsService (proto/attention3d/v1), each RPC a thin translation into
// the service layer. Every call carries "authorization: Bearer <token>"; errors become gRPC
// codes through GrpcStatusFor (status_mapping.h) only.

#include <memory>

#include <grpcpp/grpcpp.h>

#include "server/api/request_metrics.h"
#include "server/service/service.h"

namespace a3d::server {

class GrpcFrontEnd {
 public:
  // `service` and `counters` are not owned and must outlive this object.
  GrpcFrontEnd(Service* service, RequestCounters* counters);
  ~GrpcFrontEnd();
  GrpcFrontEnd(const GrpcFrontEnd&) = delete;
  GrpcFrontEnd& operator=(const GrpcFrontEnd&) = delete;

  // Registers the eight services; this object must outlive the server built from `builder`.
  void RegisterWith(grpc::ServerBuilder* builder);

  // Open WatchJob streams end with UNAVAILABLE at their next wake-up (call before
  // Service::Shutdown, which wakes them).
  void BeginShutdown();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace a3d::server

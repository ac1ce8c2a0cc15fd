#pragma once
// Internal to the lease loop: everything that happens to one leased job.

#include <string>

#include "attention3d/v1/blobs.grpc.pb.h"
#include "attention3d/v1/jobs.grpc.pb.h"
#include "workers/lease_loop.h"

namespace a3d::workers {

enum class JobOutcome { kSucceeded, kFailed, kCancelled, kLost };

// Downloads the inputs, runs the stage with heartbeats, uploads the outputs and completes
// the job (or drops it when the lease is lost). Never throws; logs what happened.
JobOutcome RunLeasedJob(attention3d::v1::WorkerService::Stub& workers, attention3d::v1::BlobService::Stub& blobs,
                        const attention3d::v1::LeaseJobResponse& lease, const std::string& worker_id,
                        const WorkerOptions& options, const StopSignal& stop);

}  // namespace a3d::workers

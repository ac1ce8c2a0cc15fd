#pragma once
// Test support (compiled into the CLI tests only): an in-memory a3d-server on a loopback
// port 0 with just enough of StudyService, BlobService (verified uploads, downloads),
// JobService (submit, scripted WatchJob streams), AccessService (whoami, tokens) and
// AnalyticsService (results, statistics) and RoiService for the `a3d` server commands.

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "attention3d/v1/access.pb.h"
#include "attention3d/v1/analytics.pb.h"
#include "attention3d/v1/blobs.pb.h"
#include "attention3d/v1/jobs.pb.h"
#include "attention3d/v1/rois.pb.h"
#include "attention3d/v1/studies.pb.h"

namespace a3d::client::testing {

namespace pb = ::attention3d::v1;

inline constexpr char kFakeToken[] = "test-secret";

// Everything the fake knows; tests read and seed it under `mutex`.
struct FakeA3dState {
  std::mutex mutex;
  std::vector<pb::Study> studies;
  std::vector<pb::Participant> participants;
  std::vector<pb::Scan> scans;
  std::vector<pb::Recording> recordings;
  std::map<std::string, std::string> blobs;        // sha256 -> bytes
  std::map<std::string, std::string> media_types;  // sha256 -> media type of its first upload
  std::map<std::string, pb::Upload> uploads;
  std::map<std::string, std::string> upload_data;
  std::vector<pb::SubmitJobRequest> submitted;
  std::vector<pb::Job> jobs;  // what GetJob and ListJobs (study and state filters) answer
  // WatchJob(id) sends these in order and ends the stream (NOT_FOUND when absent).
  std::map<int64_t, std::vector<pb::Job>> watch_scripts;
  std::vector<pb::Result> results;
  pb::GetAoiStatisticsResponse statistics;
  std::vector<pb::CreateTokenRequest> token_requests;
  // RoiService: definitions by study (SetRoiDefinitions reads roi_definitions.json from the
  // uploaded folder), 3D ROIs by model (ListModelRois answers NOT_FOUND for other models),
  // manual polygons by scan; the last replace request as sent.
  std::map<int64_t, pb::RoiDefinitions> roi_definitions;
  std::map<int64_t, pb::ModelRois> model_rois;
  std::map<int64_t, pb::ScanRoiPolygons> scan_polygons;
  pb::ReplaceModelRoisRequest last_replace;

  // Stores `bytes` as a blob (as a finished upload would) and returns its reference.
  pb::BlobRef AddBlob(const std::string& bytes, const std::string& media_type);
};

class FakeA3dServer {
 public:
  explicit FakeA3dServer(std::shared_ptr<FakeA3dState> state);
  ~FakeA3dServer();
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  void Shutdown();

 private:
  std::shared_ptr<FakeA3dState> state_;
  std::vector<std::unique_ptr<grpc::Service>> services_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
};

}  // namespace a3d::client::testing

// End to end on loopback, with the real programs: a3d-server, two a3d-worker processes and
// a3d-capture replaying a tiny a3d-sim capture. Checks, in one run (ctest runs each TEST in
// its own process, and the capture takes seconds to generate):
//   - the capture streams in, the ingest jobs succeed, REST lists what was uploaded;
//   - a worker that stops heartbeating loses its lease, another worker completes the job,
//     and the first one's late completion is refused (nothing done twice); a real worker
//     killed with SIGKILL mid-job: its lease expires and another worker completes the job;
//   - the server killed (SIGKILL) mid-upload and restarted: the upload resumes, the blob
//     verifies, and the workers carry on; killed again while a3d-capture streams: the agent
//     resumes and the recording arrives whole, once;
//   - wrong token: 401 / UNAUTHENTICATED; analyst of another study: 403 / PERMISSION_DENIED;
//   - oversized, truncated and checksum-mismatched uploads are refused, leaving nothing.
// A second test uploads a scan with `a3d upload scan`, runs build-model on a worker after
// its ingest job, and checks the registered model and its trajectory against the truth;
// then fuse-mesh, and on an uploaded recording of the same aisle localize-recording and
// map-gaze, whose gaze points are checked against the true ones.
#include <signal.h>

// Eigen first: a header below (resolv.h via gRPC) defines a macro that breaks Eigen.
#include "core/eval/evaluate.h"
#include "core/eval/fixation_metrics.h"
#include "core/eval/gaze_metrics.h"
#include "core/eval/mesh_metrics.h"
#include "core/eval/result_tables.h"
#include "core/eval/roi_definition_ids.h"
#include "core/eval/statistics.h"
#include "core/eval/trajectory_metrics.h"
#include "core/mesh/ply_io.h"
#include "core/raycast/raycast_scene.h"
#include "core/scan/tum_format.h"

#include <fstream>
#include <random>
#include <regex>
#include <string>

#include <grpcpp/grpcpp.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "attention3d/v1/access.grpc.pb.h"
#include "attention3d/v1/analytics.grpc.pb.h"
#include "attention3d/v1/blobs.grpc.pb.h"
#include "attention3d/v1/jobs.grpc.pb.h"
#include "attention3d/v1/studies.grpc.pb.h"
#include "core/util/sha256.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "proto/rpc/blob_transfer.h"
#include "proto/rpc/channel.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

namespace fs = std::filesystem;
namespace pb = ::attention3d::v1;
using ::testing::HasSubstr;
using testing::Subprocess;

constexpr auto kStartTimeout = std::chrono::seconds(60);


struct Ports {
  int grpc = 0;
  int http = 0;
};

class Cluster {
 public:
  explicit Cluster(const fs::path& root) : root_(root) { fs::create_directories(root_ / "logs"); }

  // Starts a3d-server on `ports` (0: pick) and returns the ports it listens on.
  Ports StartServer(Ports ports = {}, int64_t max_upload_bytes = 8 << 20) {
    server_ = Subprocess::Start({A3D_SERVER_BINARY, "--data-dir", (root_ / "server").string(), "--grpc-port",
                                 std::to_string(ports.grpc), "--http-port", std::to_string(ports.http),
                                 "--max-upload-bytes", std::to_string(max_upload_bytes)},
                                root_ / "logs" / "server.err");
    // The one stdout line: "a3d-server: listening grpc=127.0.0.1:P http=127.0.0.1:Q".
    const std::regex listening(R"(listening grpc=[^:]+:(\d+) http=[^:]+:(\d+))");
    while (auto line = server_->ReadLine(kStartTimeout)) {
      std::smatch match;
      if (std::regex_search(*line, match, listening)) {
        ports_ = {std::stoi(match[1]), std::stoi(match[2])};
        return ports_;
      }
    }
    ADD_FAILURE() << "a3d-server did not report its ports; stderr:\n" << testing::ReadTextFile(root_ / "logs" / "server.err");
    return {};
  }

  void KillServer() {
    server_->Signal(SIGKILL);
    EXPECT_EQ(server_->Wait(), -SIGKILL);
  }

  std::string AdminToken() const {
    std::string token = testing::ReadTextFile(root_ / "server" / "admin.token");
    while (!token.empty() && (token.back() == '\n' || token.back() == ' ')) token.pop_back();
    return token;
  }

  std::string grpc_address() const { return "127.0.0.1:" + std::to_string(ports_.grpc); }
  const fs::path& root() const { return root_; }
  Ports ports() const { return ports_; }

 private:
  fs::path root_;
  std::unique_ptr<Subprocess> server_;
  Ports ports_;
};

std::shared_ptr<grpc::Channel> Channel(const std::string& address) {
  rpc::ChannelOptions options;
  options.address = address;
  auto channel = rpc::MakeChannel(options);
  EXPECT_TRUE(channel.ok()) << channel.status();
  return *channel;
}

std::string RandomBytes(size_t size, uint32_t seed) {
  std::mt19937 random(seed);
  std::string bytes(size, '\0');
  for (char& c : bytes) c = static_cast<char>(random() & 0xff);
  return bytes;
}

absl::Status Call(const std::string& token, const std::function<grpc::Status(grpc::ClientContext*)>& call) {
  grpc::ClientContext context;
  rpc::PrepareContext(&context, token, std::chrono::seconds(30));
  return rpc::FromGrpc(call(&context));
}

// The first call after a server restart: it waits for the server (wait_for_ready) and, like
// any client, retries when it meets the connection the killed server left behind
// (UNAVAILABLE "Socket closed").
absl::Status CallAfterRestart(const std::string& token, const std::function<grpc::Status(grpc::ClientContext*)>& call) {
  absl::Status status;
  for (int attempt = 0; attempt < 5; ++attempt) {
    status = Call(token, [&](grpc::ClientContext* c) {
      c->set_wait_for_ready(true);
      return call(c);
    });
    if (!absl::IsUnavailable(status)) break;
  }
  return status;
}

// Blocks on the WatchJob stream until the job reaches a final state.
pb::Job WatchUntilFinal(pb::JobService::Stub& jobs, const std::string& token, int64_t job_id) {
  grpc::ClientContext context;
  rpc::PrepareContext(&context, token, std::chrono::seconds(240));
  pb::WatchJobRequest request;
  request.mutable_id()->set_value(job_id);
  auto reader = jobs.WatchJob(&context, request);
  pb::Job job;
  pb::Job last;
  while (reader->Read(&job)) last = job;
  const grpc::Status status = reader->Finish();
  EXPECT_TRUE(status.ok()) << status.error_message();
  return last;
}

std::string CaptureCommand(const Cluster& cluster, const std::string& token, int64_t study, const std::string& what) {
  return absl::StrCat(A3D_CAPTURE_BINARY, " --server ", cluster.grpc_address(), " --token ", token, " --study ", study,
                      " --speed fast ", what);
}

TEST(ServiceEndToEnd, CaptureIngestFailoverRestartAndAccess) {
  testing::TempDir dir;
  // ------------------------------------------------------------------ a tiny capture
  testing::WriteTextFile(dir / "tiny.json", testing::kTinySimConfig);
  const fs::path capture = dir / "capture";
  const auto sim = testing::RunCommand(absl::StrCat(A3D_SIM_BINARY, " --seed 3 --config ", (dir / "tiny.json").string(),
                                                    " --out ", capture.string()));
  ASSERT_EQ(sim.exit_code, 0) << sim.err;

  // ------------------------------------------------------------------ server, study, tokens
  Cluster cluster(dir / "cluster");
  const Ports ports = cluster.StartServer();
  ASSERT_GT(ports.grpc, 0);
  const std::string admin = cluster.AdminToken();
  ASSERT_FALSE(admin.empty());
  auto channel = Channel(cluster.grpc_address());
  auto studies = pb::StudyService::NewStub(channel);
  auto access = pb::AccessService::NewStub(channel);
  auto jobs = pb::JobService::NewStub(channel);
  auto blobs = pb::BlobService::NewStub(channel);
  auto workers_api = pb::WorkerService::NewStub(channel);
  // A fresh channel and stubs after a server restart.
  auto reconnect = [&] {
    channel = Channel(cluster.grpc_address());
    studies = pb::StudyService::NewStub(channel);
    jobs = pb::JobService::NewStub(channel);
    blobs = pb::BlobService::NewStub(channel);
    workers_api = pb::WorkerService::NewStub(channel);
  };

  auto create_study = [&](const std::string& name) {
    pb::CreateStudyRequest request;
    request.set_name(name);
    pb::Study study;
    EXPECT_TRUE(Call(admin, [&](auto* c) { return studies->CreateStudy(c, request, &study); }).ok());
    return study.id().value();
  };
  const int64_t shop = create_study("shop");
  const int64_t museum = create_study("museum");
  auto create_token = [&](const std::string& name, pb::Role role, std::vector<int64_t> scope) {
    pb::CreateTokenRequest request;
    request.set_name(name);
    request.set_role(role);
    for (int64_t s : scope) request.add_study_ids()->set_value(s);
    pb::CreateTokenResponse response;
    EXPECT_TRUE(Call(admin, [&](auto* c) { return access->CreateToken(c, request, &response); }).ok());
    return response.token();
  };
  const std::string worker_token = create_token("workers", pb::ROLE_WORKER, {});
  const std::string capture_token = create_token("agent", pb::ROLE_CAPTURE, {shop});
  const std::string museum_analyst = create_token("curator", pb::ROLE_ANALYST, {museum});

  // ------------------------------------------------------------------ stream the scan
  const auto scan_run = testing::RunCommand(CaptureCommand(cluster, capture_token, shop, "scan " + (capture / "scan").string()));
  ASSERT_EQ(scan_run.exit_code, 0) << scan_run.out << scan_run.err;
  pb::ListScansRequest list_scans;
  list_scans.mutable_study_id()->set_value(shop);
  pb::ListScansResponse scans;
  ASSERT_TRUE(Call(admin, [&](auto* c) { return studies->ListScans(c, list_scans, &scans); }).ok());
  ASSERT_EQ(scans.scans_size(), 1);
  const int64_t scan_job = scans.scans(0).ingest_job_id().value();

  // ------------------------------------------------------------------ a worker that dies
  // This test leases the scan's ingest job as worker "doomed" and never heartbeats, which
  // is what a killed worker looks like to the server.
  pb::LeaseJobRequest lease_request;
  lease_request.set_worker_id("doomed");
  lease_request.add_job_types("ingest");
  lease_request.set_lease_duration_ms(1500);
  pb::LeaseJobResponse doomed;
  ASSERT_TRUE(Call(worker_token, [&](auto* c) { return workers_api->LeaseJob(c, lease_request, &doomed); }).ok());
  ASSERT_TRUE(doomed.leased());
  ASSERT_EQ(doomed.job().id().value(), scan_job);

  // ------------------------------------------------------------------ two real workers
  std::vector<std::unique_ptr<Subprocess>> workers;
  for (int i = 1; i <= 2; ++i) {
    workers.push_back(Subprocess::Start({A3D_WORKER_BINARY, "--server", cluster.grpc_address(), "--token", worker_token,
                                         "--worker-id", "w" + std::to_string(i), "--lease-ms", "5000"},
                                        cluster.root() / "logs" / ("worker" + std::to_string(i) + ".err"),
                                        cluster.root() / "logs" / ("worker" + std::to_string(i) + ".out")));
  }

  // ------------------------------------------------------------------ server killed mid-upload
  const std::string big = RandomBytes(3 << 20, 7);
  pb::CreateUploadRequest create_upload;
  create_upload.mutable_study_id()->set_value(shop);
  create_upload.set_size_bytes(static_cast<int64_t>(big.size()));
  create_upload.set_sha256(Sha256Hex(big));
  create_upload.set_media_type("application/octet-stream");
  pb::Upload upload;
  ASSERT_TRUE(Call(capture_token, [&](auto* c) { return blobs->CreateUpload(c, create_upload, &upload); }).ok());
  {
    grpc::ClientContext context;
    rpc::PrepareContext(&context, capture_token, std::chrono::seconds(30));
    pb::Upload after_first;
    auto writer = blobs->UploadChunks(&context, &after_first);
    pb::UploadChunk chunk;
    chunk.set_upload_id(upload.upload_id());
    chunk.set_offset(0);
    chunk.set_data(big.substr(0, 1 << 20));
    ASSERT_TRUE(writer->Write(chunk));
    writer->WritesDone();
    ASSERT_TRUE(writer->Finish().ok());
    EXPECT_EQ(after_first.committed_bytes(), 1 << 20);
  }
  cluster.KillServer();
  ASSERT_EQ(cluster.StartServer(ports).grpc, ports.grpc) << "restart on the same ports";
  reconnect();
  pb::GetUploadRequest get_upload;
  get_upload.set_upload_id(upload.upload_id());
  pb::Upload resumed;
  const absl::Status resumed_status =
      CallAfterRestart(capture_token, [&](auto* c) { return blobs->GetUpload(c, get_upload, &resumed); });
  ASSERT_TRUE(resumed_status.ok()) << resumed_status << "\n" << testing::ReadTextFile(cluster.root() / "logs" / "server.err");
  EXPECT_EQ(resumed.committed_bytes(), 1 << 20);
  EXPECT_EQ(resumed.state(), pb::UPLOAD_STATE_OPEN);
  {
    grpc::ClientContext context;
    rpc::PrepareContext(&context, capture_token, std::chrono::seconds(30));
    pb::Upload done;
    auto writer = blobs->UploadChunks(&context, &done);
    for (int64_t offset = resumed.committed_bytes(); offset < static_cast<int64_t>(big.size()); offset += 1 << 20) {
      pb::UploadChunk chunk;
      chunk.set_upload_id(upload.upload_id());
      chunk.set_offset(offset);
      chunk.set_data(big.substr(offset, 1 << 20));
      ASSERT_TRUE(writer->Write(chunk));
    }
    writer->WritesDone();
    ASSERT_TRUE(writer->Finish().ok());
    EXPECT_EQ(done.state(), pb::UPLOAD_STATE_COMPLETE);
    EXPECT_EQ(done.blob().sha256(), Sha256Hex(big));
  }
  {
    rpc::TransferOptions options;
    options.token = capture_token;
    pb::BlobRef ref;
    ref.set_sha256(Sha256Hex(big));
    ref.set_size_bytes(static_cast<int64_t>(big.size()));
    auto bytes = rpc::DownloadBlobBytes(*blobs, ref, options);
    ASSERT_TRUE(bytes.ok()) << bytes.status();
    EXPECT_TRUE(*bytes == big) << "the resumed blob reads back verified and equal";
  }

  // ------------------------------------------------------------------ failover completes the job
  const pb::Job scan_ingest = WatchUntilFinal(*jobs, admin, scan_job);
  EXPECT_EQ(scan_ingest.state(), pb::JOB_STATE_SUCCEEDED) << scan_ingest.last_error();
  EXPECT_EQ(scan_ingest.attempts(), 2) << "the doomed worker's lease expired; one more attempt ran";
  EXPECT_NE(scan_ingest.worker_id(), "doomed");
  EXPECT_THAT(scan_ingest.last_error(), HasSubstr("doomed"));
  EXPECT_GT(scan_ingest.outputs_size(), 0);
  pb::CompleteJobRequest late;
  *late.mutable_id() = doomed.job().id();
  late.set_lease_token(doomed.lease_token());
  late.set_succeeded(true);
  pb::Job ignored;
  const absl::Status late_status =
      Call(worker_token, [&](auto* c) { return workers_api->CompleteJob(c, late, &ignored); });
  EXPECT_EQ(late_status.code(), absl::StatusCode::kFailedPrecondition) << late_status;

  // ------------------------------------------------------------------ stream the recording
  const auto recording_run = testing::RunCommand(
      CaptureCommand(cluster, capture_token, shop, "recording " + (capture / "recordings" / "P01").string() + " --participant P01"));
  ASSERT_EQ(recording_run.exit_code, 0) << recording_run.out << recording_run.err;
  pb::ListRecordingsRequest list_recordings;
  list_recordings.mutable_study_id()->set_value(shop);
  pb::ListRecordingsResponse recordings;
  ASSERT_TRUE(Call(admin, [&](auto* c) {
                return studies->ListRecordings(c, list_recordings, &recordings);
              }).ok());
  ASSERT_EQ(recordings.recordings_size(), 1);
  const pb::Job recording_ingest = WatchUntilFinal(*jobs, admin, recordings.recordings(0).ingest_job_id().value());
  EXPECT_EQ(recording_ingest.state(), pb::JOB_STATE_SUCCEEDED) << recording_ingest.last_error();

  // ------------------------------------------------------------------ REST lists what came in
  httplib::Client http("127.0.0.1", ports.http);
  const httplib::Headers auth = {{"Authorization", "Bearer " + admin}};
  auto listed = http.Get(absl::StrCat("/v1/studies/", shop, "/scans").c_str(), auth);
  ASSERT_TRUE(listed);
  ASSERT_EQ(listed->status, 200) << listed->body;
  const auto scans_json = nlohmann::json::parse(listed->body);
  ASSERT_EQ(scans_json["scans"].size(), 1u);
  EXPECT_EQ(scans_json["scans"][0]["state"], "CAPTURE_STATE_READY");
  EXPECT_NE(scans_json["scans"][0].value("frameCount", std::string("0")), "0") << "the ingest summary fills it";
  listed = http.Get(absl::StrCat("/v1/studies/", shop, "/recordings").c_str(), auth);
  ASSERT_TRUE(listed);
  ASSERT_EQ(listed->status, 200) << listed->body;
  const auto recordings_json = nlohmann::json::parse(listed->body);
  ASSERT_EQ(recordings_json["recordings"].size(), 1u);
  EXPECT_EQ(recordings_json["recordings"][0]["state"], "CAPTURE_STATE_READY");
  listed = http.Get(absl::StrCat("/v1/studies/", shop, "/participants").c_str(), auth);
  ASSERT_TRUE(listed);
  EXPECT_THAT(listed->body, HasSubstr("\"P01\""));
  listed = http.Get(absl::StrCat("/v1/studies/", shop, "/results").c_str(), auth);
  ASSERT_TRUE(listed);
  EXPECT_THAT(listed->body, HasSubstr("ingest.summary"));

  // ------------------------------------------------------------------ access control
  auto unauthenticated = http.Get("/v1/studies", {{"Authorization", "Bearer a3d_not_a_token"}});
  ASSERT_TRUE(unauthenticated);
  EXPECT_EQ(unauthenticated->status, 401);
  pb::ListStudiesResponse ignored_list;
  EXPECT_EQ(Call("a3d_not_a_token", [&](auto* c) {
              return studies->ListStudies(c, pb::ListStudiesRequest(), &ignored_list);
            }).code(),
            absl::StatusCode::kUnauthenticated);
  auto forbidden = http.Get(absl::StrCat("/v1/studies/", shop, "/recordings").c_str(),
                            {{"Authorization", "Bearer " + museum_analyst}});
  ASSERT_TRUE(forbidden);
  EXPECT_EQ(forbidden->status, 403) << forbidden->body;
  EXPECT_EQ(Call(museum_analyst, [&](auto* c) {
              return studies->ListRecordings(c, list_recordings, &recordings);
            }).code(),
            absl::StatusCode::kPermissionDenied);
  EXPECT_EQ(http.Get("/healthz")->status, 200);

  // ------------------------------------------------------------------ bad uploads leave nothing
  // Oversized: the server runs with --max-upload-bytes 8 MiB.
  const std::string small = "attention";
  nlohmann::json oversized = {{"studyId", {{"value", std::to_string(shop)}}}, {"sizeBytes", std::to_string(9 << 20)},
                              {"sha256", Sha256Hex(small)}};
  auto too_big = http.Post("/v1/uploads", auth, oversized.dump(), "application/json");
  ASSERT_TRUE(too_big);
  EXPECT_EQ(too_big->status, 413) << too_big->body;
  EXPECT_THAT(too_big->body, HasSubstr("--max-upload-bytes"));
  // Checksum mismatch: declared for other bytes.
  nlohmann::json mismatched = {{"studyId", {{"value", std::to_string(shop)}}}, {"sizeBytes", std::to_string(small.size())},
                               {"sha256", Sha256Hex("other bytes")}};
  auto created = http.Post("/v1/uploads", auth, mismatched.dump(), "application/json");
  ASSERT_TRUE(created);
  ASSERT_EQ(created->status, 200) << created->body;
  const std::string mismatch_id = nlohmann::json::parse(created->body)["uploadId"];
  auto put = http.Put(("/v1/uploads/" + mismatch_id + "?offset=0").c_str(), auth, small, "application/octet-stream");
  ASSERT_TRUE(put);
  EXPECT_EQ(put->status, 422) << put->body;
  EXPECT_THAT(put->body, HasSubstr("discarded"));
  EXPECT_EQ(http.Get(("/v1/blobs/" + Sha256Hex(small)).c_str(), auth)->status, 404);
  EXPECT_EQ(http.Get(("/v1/uploads/" + mismatch_id).c_str(), auth)->status, 404);
  // Truncated: only part of the bytes arrive; the upload stays open and invisible.
  nlohmann::json truncated = {{"studyId", {{"value", std::to_string(shop)}}}, {"sizeBytes", std::to_string(small.size())},
                              {"sha256", Sha256Hex(small)}};
  created = http.Post("/v1/uploads", auth, truncated.dump(), "application/json");
  ASSERT_TRUE(created);
  const std::string truncated_id = nlohmann::json::parse(created->body)["uploadId"];
  put = http.Put(("/v1/uploads/" + truncated_id + "?offset=0").c_str(), auth, small.substr(0, 4), "application/octet-stream");
  ASSERT_TRUE(put);
  EXPECT_EQ(put->status, 200) << put->body;
  EXPECT_EQ(nlohmann::json::parse(put->body)["state"], "UPLOAD_STATE_OPEN");
  EXPECT_EQ(http.Get(("/v1/blobs/" + Sha256Hex(small)).c_str(), auth)->status, 404);

  // ------------------------------------------------------------------ the agent across a server restart
  // The recording again, as participant P02, at the recorded pace (2 s): once the agent
  // reports acknowledged messages, the server is killed and restarted; the agent reconnects,
  // resumes from the server's committed_seq and finishes; the recording is whole.
  auto agent = Subprocess::Start(
      {"/bin/sh", "-c",
       absl::StrCat("exec ", A3D_CAPTURE_BINARY, " --server ", cluster.grpc_address(), " --token ", capture_token,
                    " --study ", shop, " --speed realtime recording ", (capture / "recordings" / "P01").string(),
                    " --participant P02 2>&1")},
      cluster.root() / "logs" / "agent.err");
  const std::regex acked(R"(acked ([1-9]\d*))");
  std::string agent_output;
  bool killed = false;
  while (auto line = agent->ReadLine(kStartTimeout)) {
    agent_output += *line + "\n";
    if (!killed && std::regex_search(*line, acked) && line->find("finishing") == std::string::npos) {
      cluster.KillServer();
      ASSERT_EQ(cluster.StartServer(ports).grpc, ports.grpc);
      killed = true;
    }
  }
  ASSERT_TRUE(killed) << "the agent never reported an acknowledged message:\n" << agent_output;
  ASSERT_EQ(agent->Wait(), 0) << agent_output;
  EXPECT_THAT(agent_output, HasSubstr("reconnects"));
  EXPECT_THAT(agent_output, HasSubstr("registered recording"));
  reconnect();
  pb::ListRecordingsResponse after_restart;
  const absl::Status listed_status = CallAfterRestart(
      admin, [&](auto* c) { return studies->ListRecordings(c, list_recordings, &after_restart); });
  ASSERT_TRUE(listed_status.ok()) << listed_status;
  ASSERT_EQ(after_restart.recordings_size(), 2) << "P02 registered exactly once";
  const pb::Job p02_ingest = WatchUntilFinal(*jobs, admin, after_restart.recordings(1).ingest_job_id().value());
  EXPECT_EQ(p02_ingest.state(), pb::JOB_STATE_SUCCEEDED) << p02_ingest.last_error();
  pb::GetRecordingRequest get_p01, get_p02;
  *get_p01.mutable_id() = after_restart.recordings(0).id();
  *get_p02.mutable_id() = after_restart.recordings(1).id();
  pb::Recording p01, p02;
  ASSERT_TRUE(Call(admin, [&](auto* c) { return studies->GetRecording(c, get_p01, &p01); }).ok());
  ASSERT_TRUE(Call(admin, [&](auto* c) { return studies->GetRecording(c, get_p02, &p02); }).ok());
  EXPECT_EQ(p02.tree().sha256(), p01.tree().sha256()) << "no message lost or duplicated: the same folder";
  EXPECT_EQ(p02.gaze().count(), p01.gaze().count());

  for (auto& worker : workers) worker->Signal(SIGTERM);
  for (auto& worker : workers) EXPECT_EQ(worker->Wait(), 0) << testing::ReadTextFile(worker->stderr_file());
  workers.clear();

  // ------------------------------------------------------------------ a real worker killed mid-job
  // Re-ingest the recording (the stage decodes its whole video: seconds of work). Worker
  // "victim" is the only one running; the moment the job shows it leased, the worker is
  // killed with SIGKILL. Its lease expires and worker "heir" completes the job.
  pb::SubmitJobRequest again;
  again.set_type("ingest");
  *again.mutable_subject()->mutable_recording_id() = recordings.recordings(0).id();
  pb::Job resubmitted;
  ASSERT_TRUE(Call(admin, [&](auto* c) { return jobs->SubmitJob(c, again, &resubmitted); }).ok());
  auto start_worker = [&](const std::string& id) {
    return Subprocess::Start({A3D_WORKER_BINARY, "--server", cluster.grpc_address(), "--token", worker_token,
                              "--worker-id", id, "--lease-ms", "2000"},
                             cluster.root() / "logs" / (id + ".err"), cluster.root() / "logs" / (id + ".out"));
  };
  auto victim = start_worker("victim");
  {
    grpc::ClientContext context;
    rpc::PrepareContext(&context, admin, std::chrono::seconds(120));
    pb::WatchJobRequest watch;
    *watch.mutable_id() = resubmitted.id();
    auto reader = jobs->WatchJob(&context, watch);
    pb::Job seen;
    while (reader->Read(&seen) && seen.state() == pb::JOB_STATE_QUEUED) {
    }
    victim->Signal(SIGKILL);
    EXPECT_EQ(victim->Wait(), -SIGKILL);
    ASSERT_EQ(seen.state(), pb::JOB_STATE_LEASED) << "the victim was killed before it finished";
    ASSERT_EQ(seen.worker_id(), "victim");
    context.TryCancel();
  }
  auto heir = start_worker("heir");
  const pb::Job recovered = WatchUntilFinal(*jobs, admin, resubmitted.id().value());
  EXPECT_EQ(recovered.state(), pb::JOB_STATE_SUCCEEDED) << recovered.last_error();
  EXPECT_EQ(recovered.attempts(), 2);
  EXPECT_EQ(recovered.worker_id(), "heir");
  EXPECT_THAT(recovered.last_error(), HasSubstr("victim"));
  // Its outputs were recorded once: one ingest.summary result for this job.
  pb::ListResultsRequest by_job;
  by_job.mutable_study_id()->set_value(shop);
  by_job.set_kind("ingest.summary");
  *by_job.mutable_job_id() = resubmitted.id();
  auto analytics = pb::AnalyticsService::NewStub(channel);
  pb::ListResultsResponse results;
  ASSERT_TRUE(Call(admin, [&](auto* c) { return analytics->ListResults(c, by_job, &results); }).ok());
  EXPECT_EQ(results.results_size(), 1);
  heir->Signal(SIGTERM);
  EXPECT_EQ(heir->Wait(), 0) << testing::ReadTextFile(heir->stderr_file());
}

// The aisle walked there and back (the loop must close) at 15 Hz, half the sensor's rate, so
// the turns at the aisle ends are slowed to keep the motion per frame of a 30 Hz scan: small
// enough to build in well under a minute on the worker.
// One participant walks the same aisle for 2 s with noise-free gaze (issue 7's measurement:
// the gaze error is then the mapping's own).
constexpr char kRevisitSimConfig[] = R"({
  "shop": {"room_length_m": 5.0, "shelf_length_m": 2.5},
  "scan": {"passes": 2, "speed_m_s": 0.4, "rate_hz": 15, "turn_rate_deg_s": 30},
  "hd": {"rate_hz": 1},
  "etg": {"participants": 1, "max_duration_s": 2.0, "gaze_noise_deg": 0, "gaze_bias_yaw_deg": 0,
          "gaze_bias_pitch_deg": 0}
})";

TEST(ServiceEndToEnd, BuildModelOnAnUploadedScan) {
  testing::TempDir dir;
  testing::WriteTextFile(dir / "revisit.json", kRevisitSimConfig);
  const fs::path capture = dir / "capture";
  const auto sim = testing::RunCommand(absl::StrCat(A3D_SIM_BINARY, " --seed 5 --config ", (dir / "revisit.json").string(),
                                                    " --out ", capture.string()));
  ASSERT_EQ(sim.exit_code, 0) << sim.err;

  Cluster cluster(dir / "cluster");
  ASSERT_GT(cluster.StartServer({}, int64_t{256} << 20).grpc, 0);  // keyframes.bin is ~16 MB
  const std::string admin = cluster.AdminToken();
  auto channel = Channel(cluster.grpc_address());
  auto studies = pb::StudyService::NewStub(channel);
  auto jobs = pb::JobService::NewStub(channel);
  auto blobs = pb::BlobService::NewStub(channel);
  pb::CreateStudyRequest create_study;
  create_study.set_name("shop");
  pb::Study study;
  ASSERT_TRUE(Call(admin, [&](auto* c) { return studies->CreateStudy(c, create_study, &study); }).ok());

  // Uploaded with the CLI, as a lab would.
  const auto upload = testing::RunCommand(absl::StrCat("A3D_SERVER=", cluster.grpc_address(), " A3D_TOKEN=", admin, " ",
                                                       A3D_BINARY, " --json upload scan --study ", study.id().value(), " ",
                                                       (capture / "scan").string()));
  ASSERT_EQ(upload.exit_code, 0) << upload.out << upload.err;
  const nlohmann::json uploaded = nlohmann::json::parse(upload.out);
  const int64_t scan_id = std::stoll(uploaded["id"]["value"].get<std::string>());
  const int64_t ingest_job = std::stoll(uploaded["ingestJobId"]["value"].get<std::string>());

  auto worker = Subprocess::Start({A3D_WORKER_BINARY, "--server", cluster.grpc_address(), "--token", admin,
                                   "--worker-id", "w1"},
                                  cluster.root() / "logs" / "worker.err", cluster.root() / "logs" / "worker.out");
  pb::SubmitJobRequest submit;
  submit.set_type("build-model");
  submit.mutable_subject()->mutable_scan_id()->set_value(scan_id);
  submit.add_depends_on()->set_value(ingest_job);
  pb::Job model_job;
  ASSERT_TRUE(Call(admin, [&](auto* c) { return jobs->SubmitJob(c, submit, &model_job); }).ok());
  const pb::Job done = WatchUntilFinal(*jobs, admin, model_job.id().value());
  ASSERT_EQ(done.state(), pb::JOB_STATE_SUCCEEDED)
      << done.last_error() << "\n" << testing::ReadTextFile(cluster.root() / "logs" / "worker.err");

  pb::ListModelsRequest list_models;
  *list_models.mutable_study_id() = study.id();
  pb::ListModelsResponse models;
  ASSERT_TRUE(Call(admin, [&](auto* c) { return studies->ListModels(c, list_models, &models); }).ok());
  ASSERT_EQ(models.models_size(), 1);
  const pb::Model& model = models.models(0);
  EXPECT_EQ(model.scan_id().value(), scan_id);
  EXPECT_EQ(model.job_id().value(), model_job.id().value());
  for (const char* file : {"model", "trajectory", "summary"}) EXPECT_TRUE(model.files().count(file)) << file;

  // The trajectory the worker uploaded, against the generator's truth.
  rpc::TransferOptions transfer;
  transfer.token = admin;
  absl::StatusOr<std::string> trajectory_text = rpc::DownloadBlobBytes(*blobs, model.files().at("trajectory"), transfer);
  ASSERT_TRUE(trajectory_text.ok()) << trajectory_text.status();
  absl::StatusOr<std::vector<TimedPose>> trajectory = ParseTumTrajectory(*trajectory_text, "trajectory");
  ASSERT_TRUE(trajectory.ok()) << trajectory.status();
  absl::StatusOr<std::vector<TimedPose>> truth = ReadTumTrajectory(capture / "groundtruth" / "scan_trajectory.txt");
  ASSERT_TRUE(truth.ok()) << truth.status();
  absl::StatusOr<TrajectoryErrors> errors = ComputeTrajectoryErrors(*trajectory, *truth, {});
  ASSERT_TRUE(errors.ok()) << errors.status();
  EXPECT_EQ(errors->associated_poses, static_cast<int64_t>(truth->size()));
  EXPECT_LT(errors->ate_rmse_m, 0.02);
  // The job's summary is the build report.
  const auto& summary = done.result_summary().fields();
  ASSERT_TRUE(summary.count("keyframes"));
  EXPECT_GT(summary.at("keyframes").number_value(), 5);
  EXPECT_GE(summary.at("loops_closed").number_value(), 1);

  // fuse-mesh after the model: the server passes the model's trajectory, the worker fuses
  // with it, and the mesh (aligned to the truth through the SLAM trajectory, as a3d-eval
  // does) lies on the true surface.
  pb::SubmitJobRequest fuse;
  fuse.set_type("fuse-mesh");
  fuse.mutable_subject()->mutable_scan_id()->set_value(scan_id);
  fuse.add_depends_on()->set_value(model_job.id().value());
  pb::Job mesh_job;
  ASSERT_TRUE(Call(admin, [&](auto* c) { return jobs->SubmitJob(c, fuse, &mesh_job); }).ok());
  EXPECT_EQ(mesh_job.inputs().at("trajectory").sha256(), model.files().at("trajectory").sha256());
  const pb::Job fused = WatchUntilFinal(*jobs, admin, mesh_job.id().value());
  ASSERT_EQ(fused.state(), pb::JOB_STATE_SUCCEEDED)
      << fused.last_error() << "\n" << testing::ReadTextFile(cluster.root() / "logs" / "worker.err");
  for (const char* output : {"mesh", "mesh_glb", "free_space", "summary"}) EXPECT_TRUE(fused.outputs().count(output)) << output;
  EXPECT_EQ(fused.result_summary().fields().at("poses").string_value(), "the model's trajectory (job input)");
  const fs::path mesh_path = cluster.root() / "mesh.ply";
  ASSERT_TRUE(rpc::DownloadBlobToFile(*blobs, fused.outputs().at("mesh"), mesh_path, transfer).ok());
  absl::StatusOr<TriangleMesh> mesh = ReadPly(mesh_path);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  absl::StatusOr<TriangleMesh> truth_mesh = ReadPly(capture / "groundtruth" / "scene.ply");
  ASSERT_TRUE(truth_mesh.ok()) << truth_mesh.status();
  absl::StatusOr<std::unique_ptr<RaycastScene>> truth_scene = RaycastScene::Create(*truth_mesh);
  ASSERT_TRUE(truth_scene.ok()) << truth_scene.status();
  // Completeness against the surface the scan's sensor measured (as a3d-eval scores it).
  absl::StatusOr<ObservedSurface> observed = ScanObservedSurface(capture, **truth_scene);
  ASSERT_TRUE(observed.ok()) << observed.status();
  absl::StatusOr<MeshMetrics> metrics = ComputeMeshMetrics(TransformMesh(*mesh, errors->truth_from_estimate),
                                                           *truth_mesh, **truth_scene, {}, &*observed);
  ASSERT_TRUE(metrics.ok()) << metrics.status();
  printf("fused mesh: %lld vertices, accuracy median %.4f m (mean %.4f), completeness %.3f (ROI faces %.3f)\n",
         static_cast<long long>(mesh->vertices.size()), metrics->accuracy_m.median, metrics->accuracy_m.mean,
         metrics->completeness, metrics->completeness_roi_faces.value_or(-1));
  EXPECT_LT(metrics->accuracy_m.median, 0.01);
  EXPECT_GT(metrics->completeness, 0.8);

  // ------------------------------------------------------------------ ROIs (issue 8)
  // The capture's ROI definitions are uploaded with the CLI; detect-rois (after the ingest,
  // the model and the mesh, which it propagates its detections with) and project-rois (after the detections, the model and the mesh) run on the worker with
  // what the server passes them when leased.
  const auto upload_definitions = testing::RunCommand(
      absl::StrCat("A3D_SERVER=", cluster.grpc_address(), " A3D_TOKEN=", admin, " ", A3D_BINARY,
                   " roi-definitions upload --study ", study.id().value(), " ",
                   (capture / "references" / "roi_definitions.json").string()));
  ASSERT_EQ(upload_definitions.exit_code, 0) << upload_definitions.out << upload_definitions.err;
  auto submit_for_scan = [&](const std::string& type, std::vector<int64_t> after) {
    pb::SubmitJobRequest request;
    request.set_type(type);
    request.mutable_subject()->mutable_scan_id()->set_value(scan_id);
    for (int64_t id : after) request.add_depends_on()->set_value(id);
    pb::Job job;
    EXPECT_TRUE(Call(admin, [&](auto* c) { return jobs->SubmitJob(c, request, &job); }).ok());
    return job;
  };
  const pb::Job detect_job = submit_for_scan("detect-rois", {ingest_job, model_job.id().value(), mesh_job.id().value()});
  const pb::Job project_job =
      submit_for_scan("project-rois", {detect_job.id().value(), model_job.id().value(), mesh_job.id().value()});
  const pb::Job projected = WatchUntilFinal(*jobs, admin, project_job.id().value());
  ASSERT_EQ(projected.state(), pb::JOB_STATE_SUCCEEDED)
      << projected.last_error() << "\n" << testing::ReadTextFile(cluster.root() / "logs" / "worker.err");
  pb::GetJobRequest get_detect;
  *get_detect.mutable_id() = detect_job.id();
  pb::Job detected;
  ASSERT_TRUE(Call(admin, [&](auto* c) { return jobs->GetJob(c, get_detect, &detected); }).ok());
  const auto& detection = detected.result_summary().fields();
  printf("detect-rois: %.0f detections in %.0f frames\n", detection.at("detections").number_value(),
         detection.at("frames").number_value());
  EXPECT_GT(detection.at("detections").number_value(), 0);
  // With the model and the mesh, the detections are carried to the frames without one.
  EXPECT_EQ(detected.inputs().at("mesh").sha256(), fused.outputs().at("mesh").sha256());
  EXPECT_EQ(detected.inputs().at("trajectory").sha256(), model.files().at("trajectory").sha256());
  printf("detect-rois: %.0f polygons propagated\n", detection.at("propagated").number_value());
  EXPECT_GT(detection.at("propagated").number_value(), 0);
  EXPECT_TRUE(detected.outputs().count("placements"));
  EXPECT_EQ(projected.inputs().at("polygons").sha256(), detected.outputs().at("detections").sha256());
  EXPECT_EQ(projected.inputs().at("mesh").sha256(), fused.outputs().at("mesh").sha256());
  for (const char* output : {"roi_faces", "rois", "mesh_rois", "summary"}) {
    EXPECT_TRUE(projected.outputs().count(output)) << output;
  }
  // The labelled faces are on the true ROI of the same definition, mostly.
  const fs::path roi_dir = cluster.root() / "rois";
  ASSERT_TRUE(rpc::DownloadBlobToFile(*blobs, projected.outputs().at("roi_faces"), roi_dir / "roi_faces.csv", transfer).ok());
  absl::StatusOr<std::vector<FaceRoiLabel>> labels = ReadFaceRoiCsv(roi_dir / "roi_faces.csv", mesh->faces.size());
  ASSERT_TRUE(labels.ok()) << labels.status();
  ASSERT_FALSE(labels->empty());
  absl::StatusOr<RoiIdMap> definition_ids = DefinitionIdsOfTrueRois(capture);
  ASSERT_TRUE(definition_ids.ok()) << definition_ids.status();
  const TriangleMesh aligned = TransformMesh(*mesh, errors->truth_from_estimate);
  int64_t on_their_roi = 0;
  for (const FaceRoiLabel& label : *labels) {
    const Eigen::Vector3i& face = aligned.faces[label.face_id];
    const Eigen::Vector3f centroid =
        (aligned.vertices[face[0]] + aligned.vertices[face[1]] + aligned.vertices[face[2]]) / 3.0f;
    const ClosestPoint nearest = (*truth_scene)->Closest(centroid, 0.05f);
    if (nearest.found() && DefinitionIdOf(*definition_ids, truth_mesh->face_roi[nearest.face_id]) == label.roi_id)
      ++on_their_roi;
  }
  printf("project-rois: %zu faces labelled, %.3f on the true ROI of their definition\n", labels->size(),
         static_cast<double>(on_their_roi) / labels->size());
  EXPECT_GT(on_their_roi, 0.8 * labels->size());

  // ------------------------------------------------------------------ 3D gaze of a recording
  // A recording of the same aisle is uploaded; localize-recording (after its ingest and the
  // model) and map-gaze (after the localization and the mesh) are submitted at once: the
  // server gives each its model, mesh and trajectory when it is leased.
  const auto upload_recording = testing::RunCommand(
      absl::StrCat("A3D_SERVER=", cluster.grpc_address(), " A3D_TOKEN=", admin, " ", A3D_BINARY,
                   " --json upload recording --study ", study.id().value(), " --participant P01 ",
                   (capture / "recordings" / "P01").string()));
  ASSERT_EQ(upload_recording.exit_code, 0) << upload_recording.out << upload_recording.err;
  const nlohmann::json recording = nlohmann::json::parse(upload_recording.out);
  const int64_t recording_id = std::stoll(recording["id"]["value"].get<std::string>());
  const int64_t recording_ingest = std::stoll(recording["ingestJobId"]["value"].get<std::string>());
  auto submit_for_recording = [&](const std::string& type, std::vector<int64_t> after) {
    pb::SubmitJobRequest request;
    request.set_type(type);
    request.mutable_subject()->mutable_recording_id()->set_value(recording_id);
    for (int64_t id : after) request.add_depends_on()->set_value(id);
    pb::Job job;
    EXPECT_TRUE(Call(admin, [&](auto* c) { return jobs->SubmitJob(c, request, &job); }).ok());
    return job;
  };
  const pb::Job localize_job = submit_for_recording("localize-recording", {recording_ingest, model_job.id().value()});
  const pb::Job map_job = submit_for_recording("map-gaze", {localize_job.id().value(), project_job.id().value()});
  EXPECT_EQ(localize_job.inputs().at("model").sha256(), model.files().at("model").sha256());
  EXPECT_FALSE(map_job.inputs().count("trajectory")) << "not localized yet: resolved at lease time";
  const pb::Job mapped = WatchUntilFinal(*jobs, admin, map_job.id().value());
  ASSERT_EQ(mapped.state(), pb::JOB_STATE_SUCCEEDED)
      << mapped.last_error() << "\n" << testing::ReadTextFile(cluster.root() / "logs" / "worker.err");
  pb::GetJobRequest get_localize;
  *get_localize.mutable_id() = localize_job.id();
  pb::Job localized;
  ASSERT_TRUE(Call(admin, [&](auto* c) { return jobs->GetJob(c, get_localize, &localized); }).ok());
  const auto& localization = localized.result_summary().fields();
  printf("localization: %.0f frames, rate %.3f, %.1f frames/s\n", localization.at("frames").number_value(),
         localization.at("localization_rate").number_value(), localization.at("frames_per_second").number_value());
  EXPECT_GT(localization.at("localization_rate").number_value(), 0.9);
  // The simulator's recording carries the glasses' IMU (streams/imu.csv): it came through the
  // upload and the worker read it.
  const auto& imu = localization.at("imu").struct_value().fields();
  printf("imu: %s, %.0f samples, %.0f frames filled\n", imu.at("used").bool_value() ? "used" : "not used",
         imu.at("samples").number_value(), imu.count("filled_frames") ? imu.at("filled_frames").number_value() : 0.0);
  EXPECT_GT(imu.at("samples").number_value(), 100);
  EXPECT_EQ(imu.at("skipped_rows").number_value(), 0);
  EXPECT_EQ(mapped.inputs().at("trajectory").sha256(), localized.outputs().at("trajectory").sha256());
  // The ROI-labelled mesh of the model the recording was localized in (project-rois').
  EXPECT_EQ(mapped.inputs().at("mesh").sha256(), projected.outputs().at("mesh_rois").sha256());
  // With the free space of the fuse-mesh job whose mesh project-rois labelled.
  ASSERT_TRUE(mapped.inputs().count("free_space"));
  EXPECT_EQ(mapped.inputs().at("free_space").sha256(), fused.outputs().at("free_space").sha256());
  EXPECT_EQ(mapped.result_summary().fields().at("free_space").struct_value().fields().at("source").string_value(),
            "job input 'free_space'");
  for (const char* output : {"gaze_hits", "fixations", "saliency", "saliency_values", "summary"}) {
    EXPECT_TRUE(mapped.outputs().count(output)) << output;
  }

  // The gaze points, in the truth's frame through the SLAM trajectory's alignment (as
  // a3d-eval does), against the true gaze points.
  const fs::path gaze_dir = cluster.root() / "gaze";
  ASSERT_TRUE(rpc::DownloadBlobToFile(*blobs, mapped.outputs().at("gaze_hits"), gaze_dir / "gaze_hits.csv", transfer).ok());
  ASSERT_TRUE(rpc::DownloadBlobToFile(*blobs, mapped.outputs().at("fixations"), gaze_dir / "fixations.csv", transfer).ok());
  absl::StatusOr<std::vector<GazeHit>> hits = ReadGazeHitsCsv(gaze_dir / "gaze_hits.csv");
  ASSERT_TRUE(hits.ok()) << hits.status();
  const fs::path truth_dir = capture / "groundtruth" / "recordings" / "P01";
  absl::StatusOr<std::vector<GazeTruthSample>> gaze_truth = ReadGazeTruthCsv(truth_dir / "gaze_truth.csv");
  ASSERT_TRUE(gaze_truth.ok()) << gaze_truth.status();
  EXPECT_EQ(hits->size(), gaze_truth->size()) << "one row per gaze sample";
  const GazeErrors gaze_errors = ComputeGazeErrors(*gaze_truth, *hits, errors->truth_from_estimate);
  const SampleSummary euclidean = Summarize(gaze_errors.euclidean_error_m);
  const SampleSummary angular = Summarize(gaze_errors.angular_error_deg);
  printf("gaze: %zu of %lld true hits mapped, error median %.4f m (mean %.4f), %.3f deg\n",
         gaze_errors.euclidean_error_m.size(), static_cast<long long>(gaze_errors.true_hits), euclidean.median,
         euclidean.mean, angular.median);
  EXPECT_GT(gaze_errors.euclidean_error_m.size(), 0.8 * gaze_errors.true_hits);
  EXPECT_LT(euclidean.median, 0.03);
  absl::StatusOr<std::vector<FixationInterval>> fixations = ReadFixationsCsv(gaze_dir / "fixations.csv");
  ASSERT_TRUE(fixations.ok()) << fixations.status();
  ASSERT_FALSE(fixations->empty());
  const FixationScores fixation_scores = ScoreFixations(TrueFixations(*gaze_truth), *fixations);
  printf("fixations: %lld detected, %lld of %lld true ones found\n", static_cast<long long>(fixation_scores.detected_fixations),
         static_cast<long long>(fixation_scores.found), static_cast<long long>(fixation_scores.true_fixations));
  EXPECT_GE(fixation_scores.found, fixation_scores.true_fixations / 2);
}

}  // namespace
}  // namespace a3d

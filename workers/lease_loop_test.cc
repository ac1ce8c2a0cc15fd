// The lease loop against an in-process fake a3d-server (proto/rpc/fake_services.h) on a
// loopback port: an ingest job is leased, heartbeated, its outputs uploaded and completed;
// bad input fails once, transient failures are retried; a lease lost at any point drops
// the work; cancellation completes as cancelled; the server being away is waited out.

#include "workers/lease_loop.h"

#include <thread>

#include <nlohmann/json.hpp>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "proto/rpc/blob_transfer.h"
#include "proto/rpc/channel.h"
#include "proto/rpc/fake_services.h"
#include "tests/support/test_support.h"
#include "workers/workers_testing.h"

namespace a3d::workers {
namespace {

namespace fs = std::filesystem;
namespace pb = ::attention3d::v1;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::UnorderedElementsAre;

constexpr char kToken[] = "worker-token";

class LeaseLoopTest : public ::testing::Test {
 protected:
  void SetUp() override {
    state_ = std::make_shared<testing::FakeState>();
    state_->token = kToken;
    server_ = std::make_unique<testing::FakeServer>(state_);
    ASSERT_GT(server_->port(), 0);
    channel_ = Connect(server_->address());
    options_.token = kToken;
    options_.worker_id = "test-worker";
    options_.once = true;
    options_.lease = std::chrono::milliseconds(3000);
    options_.work_dir = dir_ / "work";
    fs::create_directories(options_.work_dir);
  }

  static std::shared_ptr<grpc::Channel> Connect(const std::string& address) {
    rpc::ChannelOptions options;
    options.address = address;
    options.token = kToken;
    auto channel = rpc::MakeChannel(options);
    EXPECT_TRUE(channel.ok()) << channel.status();
    return *channel;
  }

  pb::BlobRef UploadFolder(const fs::path& dir) {
    auto stub = pb::BlobService::NewStub(channel_);
    rpc::TransferOptions transfer;
    transfer.token = kToken;
    auto tree = rpc::UploadTree(*stub, 1, dir, transfer);
    EXPECT_TRUE(tree.ok()) << tree.status();
    return tree.ok() ? *tree : pb::BlobRef();
  }

  pb::BlobRef UploadTinyRecording(const testing::TinyRecordingOptions& recording = {}) {
    testing::WriteTinyRecording(dir_ / "rec", recording);
    return UploadFolder(dir_ / "rec");
  }

  absl::StatusOr<WorkerStats> RunOnce() { return RunWorker(channel_, options_, stop_); }

  testing::TempDir dir_;
  std::shared_ptr<testing::FakeState> state_;
  std::unique_ptr<testing::FakeServer> server_;
  std::shared_ptr<grpc::Channel> channel_;
  WorkerOptions options_;
  StopSignal stop_;
};

TEST_F(LeaseLoopTest, IngestJobIsLeasedHeartbeatedUploadedAndCompleted) {
  const int64_t id = testing::AddJob(*state_, "ingest", UploadTinyRecording());
  const auto stats = RunOnce();
  ASSERT_TRUE(stats.ok()) << stats.status();
  EXPECT_EQ(stats->succeeded, 1);
  EXPECT_EQ(stats->lost, 0);
  std::lock_guard<std::mutex> lock(state_->mutex);
  ASSERT_EQ(state_->completions.size(), 1u);
  const pb::CompleteJobRequest& done = state_->completions[0];
  EXPECT_TRUE(done.succeeded()) << done.error();
  EXPECT_EQ(done.id().value(), id);
  EXPECT_EQ(done.lease_token(), "lease-1");
  std::vector<std::string> names;
  for (const auto& [name, blob] : done.outputs()) {
    names.push_back(name);
    EXPECT_TRUE(state_->blobs.count(blob.sha256())) << name;
  }
  EXPECT_THAT(names, UnorderedElementsAre("summary", "thumbnail_0", "thumbnail_1", "thumbnail_2", "thumbnail_3"));
  EXPECT_EQ(done.outputs().at("summary").media_type(), "application/json");
  EXPECT_EQ(done.outputs().at("thumbnail_0").media_type(), "image/jpeg");
  const auto summary = nlohmann::json::parse(state_->blobs.at(done.outputs().at("summary").sha256()));
  EXPECT_EQ(summary["kind"], "recording");
  EXPECT_EQ(summary["video"]["frames"], 24);
  EXPECT_EQ(done.result_summary().fields().at("kind").string_value(), "recording");
  EXPECT_EQ(done.result_summary().fields().at("gaze").struct_value().fields().at("valid").number_value(), 54);
  ASSERT_FALSE(state_->heartbeats.empty());
  EXPECT_EQ(state_->heartbeats[0].lease_token(), "lease-1");
  EXPECT_EQ(state_->heartbeats[0].lease_duration_ms(), 3000);
  EXPECT_EQ(state_->FindJob(id)->state(), pb::JOB_STATE_SUCCEEDED);
  EXPECT_EQ(state_->FindJob(id)->worker_id(), "test-worker");
  EXPECT_TRUE(fs::is_empty(options_.work_dir));  // the job folder was removed
}

TEST_F(LeaseLoopTest, BadInputFailsOnceWithTheReason) {
  testing::WriteTinyRecording(dir_ / "rec", {.frames = 40});
  const std::string bytes = testing::ReadTextFile(dir_ / "rec/scene.mp4");
  testing::WriteTextFile(dir_ / "rec/scene.mp4", bytes.substr(0, bytes.size() / 2));
  const int64_t id = testing::AddJob(*state_, "ingest", UploadFolder(dir_ / "rec"));
  const auto stats = RunOnce();
  ASSERT_TRUE(stats.ok()) << stats.status();
  EXPECT_EQ(stats->failed, 1);
  std::lock_guard<std::mutex> lock(state_->mutex);
  ASSERT_EQ(state_->completions.size(), 1u);
  EXPECT_FALSE(state_->completions[0].succeeded());
  EXPECT_FALSE(state_->completions[0].retryable());
  // Named as in the upload, not in the worker's job folder.
  EXPECT_THAT(state_->completions[0].error(), ::testing::StartsWith("scene.mp4: "));
  EXPECT_EQ(state_->FindJob(id)->state(), pb::JOB_STATE_FAILED);
}

TEST_F(LeaseLoopTest, TransientStageErrorsAreRetryable) {
  options_.run_stage = [](const std::string&, const StageContext&) -> absl::StatusOr<StageResult> {
    return absl::InternalError("out of scratch space");
  };
  testing::AddJob(*state_, "ingest", UploadTinyRecording());
  const auto stats = RunOnce();
  ASSERT_TRUE(stats.ok()) << stats.status();
  EXPECT_EQ(stats->failed, 3);  // the fake requeues retryable failures until max_attempts (3)
  std::lock_guard<std::mutex> lock(state_->mutex);
  ASSERT_EQ(state_->completions.size(), 3u);
  for (const auto& done : state_->completions) {
    EXPECT_TRUE(done.retryable());
    EXPECT_EQ(done.error(), "out of scratch space");
  }
}

// Inputs besides "tree": a FileTree blob (a model folder) arrives as a folder, any other
// blob as a file, both named by the input in StageContext::input_files; errors name the
// files by input, not by the worker's job folder.
TEST_F(LeaseLoopTest, TreeInputsArriveAsFoldersAndFileInputsAsFiles) {
  testing::WriteTextFile(dir_ / "model" / "model.json", "{}");
  testing::WriteTextFile(dir_ / "model" / "sub" / "keyframes.bin", "KF");
  testing::WriteTextFile(dir_ / "trajectory.txt", "# empty\n");
  const pb::BlobRef model = UploadFolder(dir_ / "model");
  EXPECT_EQ(model.media_type(), rpc::kTreeMediaType);
  pb::BlobRef trajectory;
  {
    auto stub = pb::BlobService::NewStub(channel_);
    rpc::TransferOptions transfer;
    transfer.token = kToken;
    auto uploaded = rpc::UploadFile(*stub, 1, dir_ / "trajectory.txt", "text/plain", transfer);
    ASSERT_TRUE(uploaded.ok()) << uploaded.status();
    trajectory = *uploaded;
  }
  const int64_t id = testing::AddJob(*state_, "localize-recording", UploadTinyRecording());
  {
    std::lock_guard<std::mutex> lock(state_->mutex);
    (*state_->FindJob(id)->mutable_inputs())["model"] = model;
    (*state_->FindJob(id)->mutable_inputs())["trajectory"] = trajectory;
  }
  std::map<std::string, fs::path> seen;
  bool model_is_folder = false;
  std::string keyframes, trajectory_text;
  options_.run_stage = [&](const std::string& type, const StageContext& context) -> absl::StatusOr<StageResult> {
    seen = context.input_files;
    model_is_folder = fs::is_directory(context.input_files.at("model"));
    keyframes = testing::ReadTextFile(context.input_files.at("model") / "sub" / "keyframes.bin");
    trajectory_text = testing::ReadTextFile(context.input_files.at("trajectory"));
    return absl::DataLossError((context.input_files.at("model") / "sub" / "keyframes.bin").string() + ": truncated");
  };
  const auto stats = RunOnce();
  ASSERT_TRUE(stats.ok()) << stats.status();
  EXPECT_EQ(seen.size(), 2u);
  EXPECT_TRUE(model_is_folder);
  EXPECT_EQ(keyframes, "KF");
  EXPECT_EQ(trajectory_text, "# empty\n");
  std::lock_guard<std::mutex> lock(state_->mutex);
  ASSERT_EQ(state_->completions.size(), 1u);
  EXPECT_EQ(state_->completions[0].error(), "model/sub/keyframes.bin: truncated");
}

TEST_F(LeaseLoopTest, LeaseLostAtTheFirstHeartbeatIsDroppedAndDoneOnce) {
  const int64_t id = testing::AddJob(*state_, "ingest", UploadTinyRecording());
  state_->heartbeat_hook = [this, id](const pb::HeartbeatRequest& request, pb::HeartbeatResponse*) {
    if (request.lease_token() != "lease-1") return grpc::Status::OK;
    state_->RevokeLease(id, /*requeue=*/true);  // as if it expired and went back to the queue
    return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION, "lease expired");
  };
  const auto stats = RunOnce();
  ASSERT_TRUE(stats.ok()) << stats.status();
  EXPECT_EQ(stats->lost, 1);
  EXPECT_EQ(stats->succeeded, 1);
  std::lock_guard<std::mutex> lock(state_->mutex);
  ASSERT_EQ(state_->completions.size(), 1u);  // only the second lease completed it
  EXPECT_EQ(state_->completions[0].lease_token(), "lease-2");
  EXPECT_TRUE(state_->completions[0].succeeded());
}

// A stage that blocks until it is told to stop, so the lease can be lost or the job
// cancelled while it runs.
struct BlockingStage {
  std::atomic<bool> started{false};
  std::atomic<bool> saw_cancel{false};
  std::shared_ptr<testing::FakeState> state;

  StageRunner Runner() {
    return [this](const std::string&, const StageContext& context) -> absl::StatusOr<StageResult> {
      {
        std::lock_guard<std::mutex> lock(state->mutex);
        started = true;
      }
      state->changed.notify_all();
      const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
      // Polls the worker's cancel check, the only signal a stage gets.
      while (!context.progress.IsCancelled() && std::chrono::steady_clock::now() < deadline) {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
      saw_cancel = context.progress.IsCancelled();
      return absl::CancelledError("stopped");
    };
  }
};

TEST_F(LeaseLoopTest, LeaseLostWhileTheStageRunsStopsItAndUploadsNothing) {
  BlockingStage stage{.state = state_};
  options_.run_stage = stage.Runner();
  options_.lease = std::chrono::milliseconds(150);  // heartbeats every 50 ms
  const int64_t id = testing::AddJob(*state_, "ingest", UploadTinyRecording());
  int upload_streams_before = 0;
  {
    std::lock_guard<std::mutex> lock(state_->mutex);
    upload_streams_before = state_->upload_streams;
  }
  state_->heartbeat_hook = [&](const pb::HeartbeatRequest&, pb::HeartbeatResponse*) {
    if (!stage.started) return grpc::Status::OK;
    state_->RevokeLease(id, /*requeue=*/false);
    return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION, "lease held by another worker");
  };
  const auto stats = RunOnce();
  ASSERT_TRUE(stats.ok()) << stats.status();
  EXPECT_TRUE(stage.saw_cancel);
  EXPECT_EQ(stats->lost, 1);
  std::lock_guard<std::mutex> lock(state_->mutex);
  EXPECT_TRUE(state_->completions.empty());
  EXPECT_EQ(state_->upload_streams, upload_streams_before);
}

TEST_F(LeaseLoopTest, CancelRequestedStopsTheStageAndCompletesAsCancelled) {
  BlockingStage stage{.state = state_};
  options_.run_stage = stage.Runner();
  options_.lease = std::chrono::milliseconds(150);
  const int64_t id = testing::AddJob(*state_, "ingest", UploadTinyRecording());
  state_->heartbeat_hook = [&](const pb::HeartbeatRequest&, pb::HeartbeatResponse* response) {
    if (stage.started) response->set_cancel_requested(true);
    return grpc::Status::OK;
  };
  const auto stats = RunOnce();
  ASSERT_TRUE(stats.ok()) << stats.status();
  EXPECT_TRUE(stage.saw_cancel);
  EXPECT_EQ(stats->cancelled, 1);
  std::lock_guard<std::mutex> lock(state_->mutex);
  ASSERT_EQ(state_->completions.size(), 1u);
  EXPECT_TRUE(state_->completions[0].cancelled());
  EXPECT_FALSE(state_->completions[0].succeeded());
  EXPECT_EQ(state_->FindJob(id)->state(), pb::JOB_STATE_CANCELLED);
}

TEST_F(LeaseLoopTest, AbandonStopsTheStageAndHandsTheJobBack) {
  BlockingStage stage{.state = state_};
  options_.run_stage = stage.Runner();
  options_.once = false;
  const int64_t id = testing::AddJob(*state_, "ingest", UploadTinyRecording());
  absl::StatusOr<WorkerStats> stats;
  std::thread worker([&] { stats = RunOnce(); });
  ASSERT_TRUE(state_->WaitFor([&] { return stage.started.load(); }));
  stop_.RequestAbandon();  // as a second SIGTERM does
  worker.join();
  ASSERT_TRUE(stats.ok()) << stats.status();
  EXPECT_TRUE(stage.saw_cancel);
  EXPECT_EQ(stats->failed, 1);
  std::lock_guard<std::mutex> lock(state_->mutex);
  ASSERT_EQ(state_->completions.size(), 1u);
  EXPECT_TRUE(state_->completions[0].retryable());
  EXPECT_THAT(state_->completions[0].error(), HasSubstr("worker test-worker stopped before finishing"));
  EXPECT_EQ(state_->FindJob(id)->state(), pb::JOB_STATE_QUEUED);  // for another worker
}

TEST_F(LeaseLoopTest, TwoLoopsServeAScanAndARecording) {
  testing::WriteTinyScan(dir_ / "scan");
  const int64_t scan = testing::AddJob(*state_, "ingest", UploadFolder(dir_ / "scan"), "scan");
  const int64_t recording = testing::AddJob(*state_, "ingest", UploadTinyRecording(), "recording");
  options_.concurrency = 2;
  const auto stats = RunOnce();
  ASSERT_TRUE(stats.ok()) << stats.status();
  EXPECT_EQ(stats->succeeded, 2);
  std::lock_guard<std::mutex> lock(state_->mutex);
  EXPECT_EQ(state_->completions.size(), 2u);
  for (const pb::Job& job : state_->jobs) EXPECT_THAT(job.worker_id(), ::testing::StartsWith("test-worker/"));
  EXPECT_EQ(state_->FindJob(scan)->result_summary().fields().at("kind").string_value(), "scan");
  EXPECT_EQ(state_->FindJob(recording)->result_summary().fields().at("kind").string_value(), "recording");
}

TEST_F(LeaseLoopTest, WaitsOutAServerThatIsAway) {
  testing::AddJob(*state_, "ingest", UploadTinyRecording());
  const int port = server_->port();
  server_->Shutdown();
  // A fresh channel: it stays idle until the worker's first call tries to connect.
  channel_ = Connect("127.0.0.1:" + std::to_string(port));
  options_.max_retry_delay = std::chrono::milliseconds(200);
  absl::StatusOr<WorkerStats> stats;
  std::thread worker([&] { stats = RunOnce(); });
  // The worker's call fails to connect: the channel reports TRANSIENT_FAILURE.
  grpc_connectivity_state channel_state = channel_->GetState(false);
  while (channel_state != GRPC_CHANNEL_TRANSIENT_FAILURE) {
    ASSERT_TRUE(channel_->WaitForStateChange(channel_state, std::chrono::system_clock::now() + std::chrono::seconds(30)));
    channel_state = channel_->GetState(false);
  }
  server_ = std::make_unique<testing::FakeServer>(state_, port);  // the server is back
  ASSERT_EQ(server_->port(), port);
  worker.join();
  ASSERT_TRUE(stats.ok()) << stats.status();
  EXPECT_GE(stats->lease_errors, 1);
  EXPECT_EQ(stats->succeeded, 1);
}

TEST_F(LeaseLoopTest, WrongTokenStopsTheWorker) {
  options_.token = "not-the-token";
  options_.once = false;  // would poll forever if the error were retried
  const auto stats = RunOnce();
  EXPECT_EQ(stats.status().code(), absl::StatusCode::kUnauthenticated);
  EXPECT_TRUE(stop_.stop_requested());
}

TEST_F(LeaseLoopTest, StopEndsAnIdleLoop) {
  options_.once = false;  // an empty queue: the loop polls until stopped
  absl::StatusOr<WorkerStats> stats;
  std::thread worker([&] { stats = RunOnce(); });
  ASSERT_TRUE(state_->WaitFor([&] { return state_->lease_requests >= 2; }));
  stop_.RequestStop();
  worker.join();  // returns only if the stop wakes the idle wait
  ASSERT_TRUE(stats.ok()) << stats.status();
  EXPECT_EQ(stats->succeeded, 0);
  EXPECT_EQ(stats->lease_errors, 0);
}

TEST(WorkerOptions, Validate) {
  WorkerOptions options;
  EXPECT_TRUE(options.Validate().ok());
  options.concurrency = 0;
  EXPECT_THAT(std::string(options.Validate().message()), HasSubstr("concurrency"));
  options.concurrency = 1;
  options.job_types = {"ingest", "fly"};
  EXPECT_THAT(std::string(options.Validate().message()), HasSubstr("job type 'fly'"));
}

}  // namespace
}  // namespace a3d::workers

// The capture agent against an in-process fake CaptureService (port 0) that keeps the
// committed_seq rules of capture.proto: duplicates ignored, gaps refused. The fake can drop
// the stream after storing a message but before acknowledging it, so the agent must resume
// and resend without the server storing anything twice.
#include <chrono>
#include <condition_variable>
#include <map>
#include <mutex>

#include <grpcpp/grpcpp.h>

#include "absl/strings/str_cat.h"
#include "attention3d/v1/capture.grpc.pb.h"
#include "client/capture/capture_agent.h"
#include "client/capture/capture_test_data.h"
#include "client/capture/recording_source.h"
#include "client/capture/scan_folder_source.h"
#include "core/capture/recording_io.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "server/capture/capture_assembler.h"
#include "tests/support/test_support.h"

namespace a3d::testing {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
constexpr char kToken[] = "capture-test-token";

class FakeCaptureService final : public pb::CaptureService::Service {
 public:
  struct Session {
    pb::CaptureOpen open;
    std::vector<pb::CaptureRequest> stored;  // seq 1..committed, each once
    int64_t duplicates = 0;
    int opens = 0;
    bool finished = false;
  };

  // Drops the stream (UNAVAILABLE) right after storing the message with these seqs, before
  // acknowledging it. Each drop happens once.
  void DropAfter(std::vector<int64_t> seqs) { drop_after_ = std::move(seqs); }
  // On the next drop, also forget all but the first stored message (a server that lost
  // data it had acknowledged as durable).
  void LoseDataOnDrop() { lose_on_drop_ = true; }
  // Acknowledge only when this many messages are unacknowledged (0: every message).
  void AckWhenInFlight(int n) { ack_when_in_flight_ = n; }

  grpc::Status Stream(grpc::ServerContext* context,
                      grpc::ServerReaderWriter<pb::CaptureResponse, pb::CaptureRequest>* stream) override {
    const auto auth = context->client_metadata().find("authorization");
    if (auth == context->client_metadata().end() ||
        std::string(auth->second.data(), auth->second.size()) != absl::StrCat("Bearer ", kToken)) {
      return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "unknown token");
    }
    pb::CaptureRequest request;
    if (!stream->Read(&request) || !request.has_open()) {
      return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "first message must be open");
    }
    std::unique_lock<std::mutex> lock(mu_);
    std::string id = request.open().session_id();
    if (id.empty()) {
      id = absl::StrCat("s", sessions_.size() + 1);
      sessions_[id].open = request.open();
    } else if (sessions_.count(id) == 0) {
      return grpc::Status(grpc::StatusCode::NOT_FOUND, "no such session");
    }
    Session& session = sessions_[id];
    ++session.opens;
    int64_t acked = Committed(session);
    stream->Write(Response(id, session));
    while (true) {
      lock.unlock();
      const bool got = stream->Read(&request);
      lock.lock();
      if (!got) return grpc::Status::OK;
      if (request.has_finish()) {
        if (request.finish().last_seq() != Committed(session)) {
          return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION, "finish before all data");
        }
        session.finished = true;
        stream->Write(Response(id, session));
        continue;
      }
      if (request.seq() <= Committed(session)) {
        ++session.duplicates;
      } else if (request.seq() != Committed(session) + 1) {
        return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION, absl::StrCat("gap before seq ", request.seq()));
      } else {
        const absl::Status valid = server::ValidateCaptureMessage(session.open, request);
        if (!valid.ok()) return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, std::string(valid.message()));
        session.stored.push_back(request);
        max_in_flight_ = std::max(max_in_flight_, request.seq() - acked);
        const auto drop = std::find(drop_after_.begin(), drop_after_.end(), request.seq());
        if (drop != drop_after_.end()) {
          drop_after_.erase(drop);
          ++drops_;
          if (lose_on_drop_) session.stored.resize(1);
          return grpc::Status(grpc::StatusCode::UNAVAILABLE, "fake server restarting");
        }
      }
      if (ack_when_in_flight_ == 0 || Committed(session) - acked >= ack_when_in_flight_) {
        stream->Write(Response(id, session));
        acked = Committed(session);
      }
    }
  }

  Session session(const std::string& id) {
    std::lock_guard<std::mutex> lock(mu_);
    return sessions_.at(id);
  }
  int64_t max_in_flight() {
    std::lock_guard<std::mutex> lock(mu_);
    return max_in_flight_;
  }
  int drops() {
    std::lock_guard<std::mutex> lock(mu_);
    return drops_;
  }

 private:
  static int64_t Committed(const Session& session) { return static_cast<int64_t>(session.stored.size()); }

  static pb::CaptureResponse Response(const std::string& id, const Session& session) {
    pb::CaptureResponse response;
    response.set_session_id(id);
    response.set_committed_seq(Committed(session));
    if (session.finished) {
      response.set_finished(true);
      if (session.open.kind() == pb::CAPTURE_KIND_SCAN) response.mutable_scan_id()->set_value(7);
      if (session.open.kind() == pb::CAPTURE_KIND_RECORDING) response.mutable_recording_id()->set_value(9);
      response.mutable_ingest_job_id()->set_value(11);
    }
    return response;
  }

  std::mutex mu_;
  std::map<std::string, Session> sessions_;
  std::vector<int64_t> drop_after_;
  int ack_when_in_flight_ = 0;
  bool lose_on_drop_ = false;
  int64_t max_in_flight_ = 0;
  int drops_ = 0;
};

class CaptureAgentTest : public ::testing::Test {
 protected:
  void SetUp() override {
    grpc::ServerBuilder builder;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port_);
    builder.RegisterService(&service_);
    server_ = builder.BuildAndStart();
    ASSERT_NE(server_, nullptr);
    ASSERT_GT(port_, 0);
  }
  void TearDown() override { server_->Shutdown(); }

  client::CaptureAgentOptions Options(int window = 4) const {
    client::CaptureAgentOptions options;
    options.channel.address = absl::StrCat("127.0.0.1:", port_);
    options.channel.token = kToken;
    options.window = window;
    options.speed = client::CaptureSpeed::kFast;
    options.max_backoff = std::chrono::milliseconds(100);
    options.response_timeout = std::chrono::seconds(20);
    return options;
  }

  static pb::CaptureOpen OpenFor(int64_t study) {
    pb::CaptureOpen open;
    open.mutable_study_id()->set_value(study);
    open.set_name("test capture");
    return open;
  }

  // The stored messages are exactly the source's messages 1..N, each once and in order.
  static void ExpectExactlyOnce(const FakeCaptureService::Session& session,
                                const std::vector<pb::CaptureRequest>& expected) {
    ASSERT_EQ(session.stored.size(), expected.size());
    for (size_t i = 0; i < expected.size(); ++i) {
      EXPECT_EQ(session.stored[i].seq(), static_cast<int64_t>(i + 1));
      EXPECT_EQ(session.stored[i].SerializeAsString(), expected[i].SerializeAsString()) << "message " << i + 1;
    }
    EXPECT_TRUE(session.finished);
  }

  FakeCaptureService service_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
};

TEST_F(CaptureAgentTest, ScanResumesAfterDropsWithoutDuplicatesOrLosses) {
  const TempDir dir;
  WriteTestScan(dir / "scan");
  absl::StatusOr<std::unique_ptr<client::CaptureSource>> expected_source = client::OpenScanFolderSource(dir / "scan");
  ASSERT_TRUE(expected_source.ok());
  const std::vector<pb::CaptureRequest> expected = DrainSource(**expected_source);
  service_.DropAfter({5, 6, 13});  // stored but never acknowledged: the agent resends them

  absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = client::OpenScanFolderSource(dir / "scan");
  ASSERT_TRUE(source.ok());
  std::vector<client::CaptureProgress> reports;
  client::CaptureAgentOptions options = Options();
  options.on_progress = [&](const client::CaptureProgress& p) { reports.push_back(p); };
  options.progress_interval = std::chrono::milliseconds(0);
  const absl::StatusOr<client::CaptureResult> result = client::RunCaptureAgent(options, OpenFor(3), **source);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->scan_id, 7);
  EXPECT_EQ(result->ingest_job_id, 11);
  EXPECT_EQ(result->last_seq, static_cast<int64_t>(expected.size()));
  EXPECT_EQ(result->progress.reconnects, 3);
  EXPECT_EQ(service_.drops(), 3);

  const FakeCaptureService::Session session = service_.session(result->session_id);
  ExpectExactlyOnce(session, expected);
  EXPECT_EQ(session.opens, 4);
  // The agent resent only what the reopened session lacked (the server's duplicate rule is
  // a safety net an honest committed_seq never needs).
  EXPECT_EQ(session.duplicates, 0);
  EXPECT_EQ(session.open.kind(), pb::CAPTURE_KIND_SCAN);
  EXPECT_EQ(session.open.study_id().value(), 3);
  EXPECT_THAT(session.open.device(), HasSubstr("replay of scan folder"));
  ASSERT_FALSE(reports.empty());
  EXPECT_EQ(reports.back().committed_seq, static_cast<int64_t>(expected.size()));
  EXPECT_GT(reports.back().bytes_sent, 0);

  ASSERT_TRUE(AssembleMessages(session.open, session.stored, dir / "assembled").ok());
  ExpectSameScan(dir / "scan", dir / "assembled");
}

TEST_F(CaptureAgentTest, RecordingResumesAndAssemblesToTheSameRecording) {
  const TempDir dir;
  WriteTestRecording(dir / "rec");
  absl::StatusOr<std::unique_ptr<client::CaptureSource>> expected_source = client::OpenRecordingSource(dir / "rec");
  ASSERT_TRUE(expected_source.ok());
  const std::vector<pb::CaptureRequest> expected = DrainSource(**expected_source);
  service_.DropAfter({2, 9});

  absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = client::OpenRecordingSource(dir / "rec");
  ASSERT_TRUE(source.ok());
  pb::CaptureOpen open = OpenFor(3);
  open.set_participant_label("P01");
  const absl::StatusOr<client::CaptureResult> result = client::RunCaptureAgent(Options(3), open, **source);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->recording_id, 9);
  EXPECT_EQ(result->progress.reconnects, 2);
  const FakeCaptureService::Session session = service_.session(result->session_id);
  ExpectExactlyOnce(session, expected);
  EXPECT_EQ(session.open.participant_label(), "P01");

  ASSERT_TRUE(AssembleMessages(session.open, session.stored, dir / "assembled").ok());
  absl::StatusOr<Recording> original = ReadNeutralRecording(dir / "rec");
  absl::StatusOr<Recording> copy = ReadNeutralRecording(dir / "assembled");
  ASSERT_TRUE(original.ok() && copy.ok());
  ExpectSameRecording(*original, *copy);
}

TEST_F(CaptureAgentTest, NeverMoreThanTheWindowUnacknowledged) {
  const TempDir dir;
  WriteTestScan(dir / "scan", {.frames = 12, .with_hd = false});
  service_.AckWhenInFlight(5);  // acks only once the agent has filled a window of 5
  absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = client::OpenScanFolderSource(dir / "scan");
  ASSERT_TRUE(source.ok());
  const absl::StatusOr<client::CaptureResult> result = client::RunCaptureAgent(Options(5), OpenFor(1), **source);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(service_.max_in_flight(), 5) << "the agent fills the window and waits for acks";
  EXPECT_EQ(result->progress.reconnects, 0);
}

TEST_F(CaptureAgentTest, RealtimeSpeedKeepsTheRecordedPace) {
  const TempDir dir;
  // 6 colour frames 60 ms apart plus the extra depth image 500 ms after the end: 0.86 s.
  WriteTestScan(dir / "scan", {.frames = 6, .with_hd = false, .with_groundtruth = false,
                               .frame_interval_ns = 60'000'000});
  absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = client::OpenScanFolderSource(dir / "scan");
  ASSERT_TRUE(source.ok());
  client::CaptureAgentOptions options = Options();
  options.speed = client::CaptureSpeed::kRealtime;
  const auto start = std::chrono::steady_clock::now();
  const absl::StatusOr<client::CaptureResult> result = client::RunCaptureAgent(options, OpenFor(1), **source);
  ASSERT_TRUE(result.ok()) << result.status();
  // The first message goes at once; the last is due (last - first) of device time later.
  EXPECT_GE(std::chrono::steady_clock::now() - start, std::chrono::milliseconds(800));
}

TEST_F(CaptureAgentTest, WrongTokenFailsAtOnceWithUnauthenticated) {
  const TempDir dir;
  WriteTestScan(dir / "scan", {.frames = 3, .with_hd = false});
  absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = client::OpenScanFolderSource(dir / "scan");
  ASSERT_TRUE(source.ok());
  client::CaptureAgentOptions options = Options();
  options.channel.token = "wrong";
  const absl::StatusOr<client::CaptureResult> result = client::RunCaptureAgent(options, OpenFor(1), **source);
  EXPECT_EQ(result.status().code(), absl::StatusCode::kUnauthenticated) << result.status();
}

TEST_F(CaptureAgentTest, DataTheServerRefusesEndsTheCaptureWithItsMessage) {
  const TempDir dir;
  WriteTestScan(dir / "scan", {.frames = 3, .with_hd = false});
  testing::WriteTextFile(dir / "scan" / "depth" / "1.png", "this is not a PNG");
  absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = client::OpenScanFolderSource(dir / "scan");
  ASSERT_TRUE(source.ok());
  const absl::StatusOr<client::CaptureResult> result = client::RunCaptureAgent(Options(), OpenFor(1), **source);
  EXPECT_EQ(result.status().code(), absl::StatusCode::kInvalidArgument) << result.status();
  EXPECT_THAT(std::string(result.status().message()), HasSubstr("depth image is not a PNG"));
}

TEST_F(CaptureAgentTest, NoServerGivesUpAfterTheConfiguredAttempts) {
  const TempDir dir;
  WriteTestScan(dir / "scan", {.frames = 2, .with_hd = false});
  absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = client::OpenScanFolderSource(dir / "scan");
  ASSERT_TRUE(source.ok());
  client::CaptureAgentOptions options = Options();
  const std::string address = options.channel.address;
  server_->Shutdown();  // nothing listens on the port any more
  options.max_reconnect_attempts = 3;
  options.max_backoff = std::chrono::milliseconds(20);
  const absl::StatusOr<client::CaptureResult> result = client::RunCaptureAgent(options, OpenFor(1), **source);
  EXPECT_EQ(result.status().code(), absl::StatusCode::kUnavailable) << result.status();
  EXPECT_THAT(std::string(result.status().message()), HasSubstr("gave up after 3 reconnect attempts to " + address));
}

TEST_F(CaptureAgentTest, ServerThatLostAcknowledgedDataIsDataLoss) {
  const TempDir dir;
  WriteTestScan(dir / "scan", {.frames = 6, .with_hd = false});
  service_.DropAfter({5});
  service_.LoseDataOnDrop();  // reopens with committed_seq 1 after acknowledging 4
  absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = client::OpenScanFolderSource(dir / "scan");
  ASSERT_TRUE(source.ok());
  const absl::StatusOr<client::CaptureResult> result = client::RunCaptureAgent(Options(), OpenFor(1), **source);
  EXPECT_EQ(result.status().code(), absl::StatusCode::kDataLoss) << result.status();
  EXPECT_THAT(std::string(result.status().message()), HasSubstr("now has committed_seq 1 but had acknowledged 4"));
}

TEST_F(CaptureAgentTest, OptionsAreValidated) {
  client::CaptureAgentOptions options = Options();
  options.window = 0;
  EXPECT_THAT(std::string(options.Validate().message()), HasSubstr("window must be >= 1"));
}

// ------------------------------------------------------------------ the a3d-capture binary
TEST_F(CaptureAgentTest, CommandLineStreamsAScanAndPrintsTheRegisteredIds) {
  const TempDir dir;
  WriteTestScan(dir / "scan", {.frames = 4});
  service_.DropAfter({3});
  const CommandResult run = RunCommand(absl::StrCat(
      A3D_CAPTURE_BINARY, " --server 127.0.0.1:", port_, " --token ", kToken,
      " --study 5 --name shelf --speed fast --window 2 scan ", ShellQuote(dir / "scan")));
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_THAT(run.out, HasSubstr("registered scan 7 (capture session s1"));
  EXPECT_THAT(run.out, HasSubstr("ingest job 11"));
  EXPECT_THAT(run.err, HasSubstr("reconnects 1"));  // the progress line on stderr
  const FakeCaptureService::Session session = service_.session("s1");
  EXPECT_EQ(session.open.name(), "shelf");
  EXPECT_EQ(session.open.study_id().value(), 5);
  ASSERT_TRUE(AssembleMessages(session.open, session.stored, dir / "assembled").ok());
  ExpectSameScan(dir / "scan", dir / "assembled");
}

TEST(CaptureCommandLine, HelpListsTheSourcesAndUsageErrorsNameTheMissingFlag) {
  const CommandResult help = RunCommand(absl::StrCat(A3D_CAPTURE_BINARY, " --help"));
  EXPECT_EQ(help.exit_code, 0);
  for (const char* word : {"scan", "recording", "device", "devices", "--speed", "--window", "--server", "--token"}) {
    EXPECT_THAT(help.out, HasSubstr(word));
  }
  const TempDir dir;
  WriteTestScan(dir / "scan", {.frames = 2, .with_hd = false});
  const CommandResult missing = RunCommand(absl::StrCat(A3D_CAPTURE_BINARY, " scan ", ShellQuote(dir / "scan")));
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_THAT(missing.err, HasSubstr("missing --server, --token (or A3D_TOKEN), --study"));
  const CommandResult no_participant =
      RunCommand(absl::StrCat(A3D_CAPTURE_BINARY, " --server h:1 --token t --study 1 recording ", ShellQuote(dir.path())));
  EXPECT_EQ(no_participant.exit_code, 2);
  EXPECT_THAT(no_participant.err, HasSubstr("--participant is required"));
}

}  // namespace
}  // namespace a3d::testing

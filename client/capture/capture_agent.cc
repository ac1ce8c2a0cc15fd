#include "client/capture/capture_agent.h"

#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <thread>

#include "absl/strings/str_cat.h"
#include "attention3d/v1/capture.grpc.pb.h"
#include "core/util/status.h"

namespace a3d::client {
namespace {

using Clock = std::chrono::steady_clock;
using Stream = grpc::ClientReaderWriter<pb::CaptureRequest, pb::CaptureResponse>;

// ------------------------------------------------------------------ source thread
// Reads the source ahead of the sender into a queue bounded by bytes, pacing by the
// messages' device time when asked, so a live device keeps being drained while the sender
// waits for acks or for a reconnect.
class SourceReader {
 public:
  SourceReader(CaptureSource& source, CaptureSpeed speed, int64_t max_buffered_bytes)
      : source_(source), speed_(speed), max_buffered_bytes_(max_buffered_bytes) {
    thread_ = std::thread([this] { Run(); });
  }
  ~SourceReader() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }

  // Waits up to `deadline` for the next message; nullopt with *done set at the end of the
  // source, nullopt with *done unset on timeout.
  absl::StatusOr<std::optional<SourceMessage>> Pop(Clock::time_point deadline, bool* done) {
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait_until(lock, deadline, [&] { return !queue_.empty() || finished_; });
    *done = false;
    if (!queue_.empty()) {
      SourceMessage message = std::move(queue_.front());
      queue_.pop_front();
      queued_bytes_ -= static_cast<int64_t>(message.request.ByteSizeLong());
      cv_.notify_all();
      return std::optional<SourceMessage>(std::move(message));
    }
    if (!finished_) return std::optional<SourceMessage>();
    if (!status_.ok()) return status_;
    *done = true;
    return std::optional<SourceMessage>();
  }

  int64_t messages_read() const {
    std::lock_guard<std::mutex> lock(mu_);
    return messages_read_;
  }

 private:
  void Run() {
    std::optional<Clock::time_point> wall_start;
    int64_t first_ns = 0;
    while (true) {
      {
        std::unique_lock<std::mutex> lock(mu_);
        cv_.wait(lock, [&] { return stop_ || queue_.empty() || queued_bytes_ < max_buffered_bytes_; });
        if (stop_) return;
      }
      absl::StatusOr<std::optional<SourceMessage>> next = source_.Next();
      if (!next.ok() || !next->has_value()) {
        std::lock_guard<std::mutex> lock(mu_);
        status_ = next.status();
        finished_ = true;
        cv_.notify_all();
        return;
      }
      SourceMessage message = std::move(**next);
      if (speed_ == CaptureSpeed::kRealtime) {
        // Pacing, not synchronisation: the recorded time between messages is kept.
        if (!wall_start) {
          wall_start = Clock::now();
          first_ns = message.timestamp_ns;
        }
        const Clock::time_point due = *wall_start + std::chrono::nanoseconds(message.timestamp_ns - first_ns);
        std::unique_lock<std::mutex> lock(mu_);
        if (cv_.wait_until(lock, due, [&] { return stop_; })) return;
      }
      std::lock_guard<std::mutex> lock(mu_);
      queued_bytes_ += static_cast<int64_t>(message.request.ByteSizeLong());
      queue_.push_back(std::move(message));
      ++messages_read_;
      cv_.notify_all();
    }
  }

  CaptureSource& source_;
  const CaptureSpeed speed_;
  const int64_t max_buffered_bytes_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<SourceMessage> queue_;
  int64_t queued_bytes_ = 0;
  int64_t messages_read_ = 0;
  bool finished_ = false;
  bool stop_ = false;
  absl::Status status_;
  std::thread thread_;
};

// ------------------------------------------------------------------ one connection
// One CaptureService.Stream call: the agent thread writes, a reader thread collects
// responses (committed_seq, finished) and wakes the writer.
class Connection {
 public:
  Connection(pb::CaptureService::Stub& stub, const std::string& token) {
    rpc::PrepareContext(&context_, token);
    stream_ = stub.Stream(&context_);
    reader_ = std::thread([this] { ReadResponses(); });
  }
  ~Connection() { Close().IgnoreError(); }

  bool Write(const pb::CaptureRequest& request, bool compress) {
    grpc::WriteOptions options;
    if (!compress) options.set_no_compression();
    if (stream_->Write(request, options)) return true;
    std::lock_guard<std::mutex> lock(mu_);
    write_failed_ = true;
    cv_.notify_all();
    return false;
  }

  struct State {
    int responses = 0;
    int64_t committed_seq = 0;
    std::optional<pb::CaptureResponse> first;
    std::optional<pb::CaptureResponse> finished;
    bool broken = false;  // the stream ended (server status pending) or a write failed
    Clock::time_point last_response;
  };

  // Waits until `ready(state)` or the stream breaks or `deadline` passes; returns a copy.
  template <typename Predicate>
  State WaitFor(Clock::time_point deadline, Predicate ready) {
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait_until(lock, deadline, [&] { return Broken() || ready(state_); });
    State state = state_;
    state.broken = Broken();
    return state;
  }

  // Ends the call and returns its status: the server's when the stream ended by itself,
  // `own_error` (after cancelling) when the agent gave up on it.
  absl::Status Close(const absl::Status& own_error = absl::OkStatus()) {
    if (closed_) return closed_status_;
    closed_ = true;
    if (!own_error.ok()) context_.TryCancel();
    {
      // A failed write ends the call; the reader sees it shortly.
      std::unique_lock<std::mutex> lock(mu_);
      if (!cv_.wait_for(lock, std::chrono::seconds(5), [&] { return read_done_; })) {
        lock.unlock();
        context_.TryCancel();
      }
    }
    reader_.join();
    const absl::Status status = rpc::FromGrpc(stream_->Finish());
    closed_status_ = own_error.ok() ? status : own_error;
    return closed_status_;
  }

  void WritesDone() { stream_->WritesDone(); }

  int64_t committed_seq() {
    std::lock_guard<std::mutex> lock(mu_);
    return state_.committed_seq;
  }

 private:
  bool Broken() const { return read_done_ || write_failed_; }

  void ReadResponses() {
    pb::CaptureResponse response;
    while (stream_->Read(&response)) {
      std::lock_guard<std::mutex> lock(mu_);
      ++state_.responses;
      state_.last_response = Clock::now();
      if (!state_.first) state_.first = response;
      state_.committed_seq = std::max(state_.committed_seq, response.committed_seq());
      if (response.finished()) state_.finished = response;
      cv_.notify_all();
    }
    std::lock_guard<std::mutex> lock(mu_);
    read_done_ = true;
    cv_.notify_all();
  }

  grpc::ClientContext context_;
  std::unique_ptr<Stream> stream_;
  std::mutex mu_;
  std::condition_variable cv_;
  State state_;
  bool read_done_ = false;
  bool write_failed_ = false;
  bool closed_ = false;
  absl::Status closed_status_;
  std::thread reader_;
};

// ------------------------------------------------------------------ the agent
struct Pending {
  pb::CaptureRequest request;
  int64_t size_bytes = 0;
  bool compress = true;
};

// Images and video are already compressed; gzip would spend CPU for nothing.
bool WorthCompressing(const pb::CaptureRequest& request) {
  return !request.has_rgbd() && !request.has_video();
}

class Agent {
 public:
  Agent(const CaptureAgentOptions& options, pb::CaptureOpen open, CaptureSource& source,
        std::shared_ptr<grpc::Channel> channel)
      : options_(options), open_(std::move(open)), source_(source),
        stub_(pb::CaptureService::NewStub(channel)) {}

  absl::StatusOr<CaptureResult> Run() {
    SourceReader reader(source_, options_.speed, options_.max_buffered_bytes);
    reader_ = &reader;
    rpc::Backoff backoff(options_.max_backoff);
    int failed_attempts = 0;
    while (true) {
      Connection connection(*stub_, options_.channel.token);
      bool opened = false;
      absl::Status status = RunConnection(connection, &opened);
      if (result_) {
        connection.WritesDone();
        connection.Close().IgnoreError();  // registered: how the call ends does not matter
        ReportProgress(/*force=*/true);
        return *result_;
      }
      status = connection.Close(status);
      if (!fatal_.ok()) return fatal_;
      Acknowledge(connection.committed_seq());  // acks that came before the stream ended
      if (status.ok()) status = absl::UnavailableError("the server ended the stream before the capture finished");
      if (!rpc::IsTransient(status)) return Annotate(status, "capture stream");
      failed_attempts = opened ? 0 : failed_attempts + 1;
      if (opened) backoff.Reset();
      if (failed_attempts >= options_.max_reconnect_attempts) {
        return Annotate(status, absl::StrCat("capture stream: gave up after ", failed_attempts,
                                             " reconnect attempts to ", options_.channel.address));
      }
      ++progress_.reconnects;
      ReportProgress(/*force=*/true);
      std::this_thread::sleep_for(backoff.Next());  // retry delay before reconnecting
    }
  }

 private:
  // Opens (or resumes) the session on `connection` and streams until finished or broken.
  absl::Status RunConnection(Connection& connection, bool* opened) {
    pb::CaptureRequest open_request;
    open_request.set_seq(0);
    *open_request.mutable_open() = open_;
    open_request.mutable_open()->set_session_id(session_id_);
    if (!connection.Write(open_request, /*compress=*/true)) return absl::OkStatus();
    const Connection::State state = connection.WaitFor(ResponseDeadline(),
                                                       [](const Connection::State& s) { return s.first.has_value(); });
    if (!state.first) return state.broken ? absl::OkStatus() : NoResponse("the open message");
    A3D_RETURN_IF_ERROR(Resume(*state.first));
    *opened = true;
    if (state.finished) return Finished(*state.finished);
    return Stream(connection);
  }

  // Takes the server's view of the session: drops what it has, refuses what cannot be.
  absl::Status Resume(const pb::CaptureResponse& response) {
    if (response.session_id().empty()) return absl::InternalError("the server answered open without a session_id");
    if (!session_id_.empty() && response.session_id() != session_id_) {
      return absl::FailedPreconditionError(absl::StrCat("asked to resume session ", session_id_,
                                                        " but the server answered with session ",
                                                        response.session_id()));
    }
    session_id_ = response.session_id();
    if (response.committed_seq() < progress_.committed_seq) {
      return absl::DataLossError(absl::StrCat("session ", session_id_, ": the server now has committed_seq ",
                                              response.committed_seq(), " but had acknowledged ",
                                              progress_.committed_seq, " as durable; those messages are gone"));
    }
    if (response.committed_seq() > last_seq_) {
      return absl::FailedPreconditionError(absl::StrCat("session ", session_id_, ": the server has committed_seq ",
                                                        response.committed_seq(), " but this agent sent only ",
                                                        last_seq_, " messages"));
    }
    Acknowledge(response.committed_seq());
    return absl::OkStatus();
  }

  void Acknowledge(int64_t committed_seq) {
    progress_.committed_seq = std::max(progress_.committed_seq, committed_seq);
    while (!unacked_.empty() && unacked_.front().request.seq() <= progress_.committed_seq) unacked_.pop_front();
  }

  absl::Status Stream(Connection& connection) {
    for (const Pending& pending : unacked_) {  // resend what the server does not have yet
      if (!Send(connection, pending)) return absl::OkStatus();
    }
    bool source_done = false;
    while (!source_done) {
      const int64_t window_floor = last_seq_ - options_.window;  // committed must reach it
      const Connection::State state = connection.WaitFor(
          ResponseDeadline(), [&](const Connection::State& s) { return s.committed_seq > window_floor; });
      Acknowledge(state.committed_seq);
      ReportProgress(false);
      if (state.broken) return absl::OkStatus();
      if (last_seq_ - progress_.committed_seq >= options_.window) return NoResponse("acknowledgements");
      A3D_ASSIGN_OR_RETURN(std::optional<SourceMessage> message, NextFromSource(connection, &source_done));
      if (!message) continue;
      A3D_ASSIGN_OR_RETURN(Pending pending, Number(std::move(*message)));
      unacked_.push_back(std::move(pending));
      if (!Send(connection, unacked_.back())) return absl::OkStatus();
    }
    return FinishSession(connection);
  }

  // The next source message, watching the connection meanwhile (acks keep arriving).
  absl::StatusOr<std::optional<SourceMessage>> NextFromSource(Connection& connection, bool* done) {
    const Clock::time_point deadline = Clock::now() + std::chrono::milliseconds(100);
    absl::StatusOr<std::optional<SourceMessage>> message = reader_->Pop(deadline, done);
    progress_.messages_read = reader_->messages_read();
    if (!message.ok()) {  // the source cannot be retried, whatever its error code
      fatal_ = Annotate(message.status(), "capture source");
      return fatal_;
    }
    return message;
  }

  absl::StatusOr<Pending> Number(SourceMessage message) {
    Pending pending;
    pending.request = std::move(message.request);
    pending.request.set_seq(last_seq_ + 1);
    pending.size_bytes = static_cast<int64_t>(pending.request.ByteSizeLong());
    pending.compress = WorthCompressing(pending.request);
    if (pending.size_bytes > options_.max_message_bytes) {
      return absl::InvalidArgumentError(absl::StrCat(
          "message ", pending.request.seq(), " (device time ", message.timestamp_ns, " ns) is ",
          pending.size_bytes, " bytes, over the per-message limit of ", options_.max_message_bytes, " bytes"));
    }
    ++last_seq_;
    return pending;
  }

  bool Send(Connection& connection, const Pending& pending) {
    if (!connection.Write(pending.request, pending.compress)) return false;
    ++progress_.messages_sent;
    progress_.bytes_sent += pending.size_bytes;
    ReportProgress(false);
    return true;
  }

  absl::Status FinishSession(Connection& connection) {
    pb::CaptureRequest finish;
    finish.set_seq(0);
    finish.mutable_finish()->set_last_seq(last_seq_);
    progress_.finishing = true;
    if (!connection.Write(finish, /*compress=*/true)) return absl::OkStatus();
    // The server assembles and registers the capture before it answers: allow it longer.
    const Clock::time_point deadline = Clock::now() + options_.finish_timeout;
    const Connection::State state =
        connection.WaitFor(deadline, [](const Connection::State& s) { return s.finished.has_value(); });
    Acknowledge(state.committed_seq);
    ReportProgress(false);
    if (state.finished) return Finished(*state.finished);
    if (state.broken) return absl::OkStatus();
    return absl::DeadlineExceededError(absl::StrCat("the server did not answer the finish message within ",
                                                    options_.finish_timeout.count(), " ms"));
  }

  absl::Status Finished(const pb::CaptureResponse& response) {
    Acknowledge(response.committed_seq());
    CaptureResult result;
    result.session_id = session_id_;
    result.kind = open_.kind();
    result.scan_id = response.scan_id().value();
    result.recording_id = response.recording_id().value();
    result.ingest_job_id = response.ingest_job_id().value();
    result.last_seq = last_seq_;
    result.progress = progress_;
    result_ = result;
    return absl::OkStatus();
  }

  Clock::time_point ResponseDeadline() const { return Clock::now() + options_.response_timeout; }

  absl::Status NoResponse(std::string_view waiting_for) const {
    return absl::DeadlineExceededError(absl::StrCat("no response from the server for ",
                                                    options_.response_timeout.count(), " ms while waiting for ",
                                                    ToAbsl(waiting_for)));
  }

  void ReportProgress(bool force) {
    if (!options_.on_progress) return;
    const Clock::time_point now = Clock::now();
    if (!force && now - last_report_ < options_.progress_interval) return;
    last_report_ = now;
    options_.on_progress(progress_);
  }

  const CaptureAgentOptions& options_;
  const pb::CaptureOpen open_;
  CaptureSource& source_;
  std::unique_ptr<pb::CaptureService::Stub> stub_;
  SourceReader* reader_ = nullptr;
  std::string session_id_;
  int64_t last_seq_ = 0;          // seq of the last message taken from the source
  std::deque<Pending> unacked_;   // seq > committed, in order
  CaptureProgress progress_;
  Clock::time_point last_report_{};
  std::optional<CaptureResult> result_;
  absl::Status fatal_;  // an error that a reconnect cannot cure
};

}  // namespace

absl::Status CaptureAgentOptions::Validate() const {
  if (window < 1) return absl::InvalidArgumentError(absl::StrCat("window must be >= 1, got ", window));
  if (max_buffered_bytes < 1) return absl::InvalidArgumentError("max_buffered_bytes must be > 0");
  if (max_message_bytes < 1) return absl::InvalidArgumentError("max_message_bytes must be > 0");
  if (max_reconnect_attempts < 1) return absl::InvalidArgumentError("max_reconnect_attempts must be >= 1");
  if (response_timeout.count() <= 0) return absl::InvalidArgumentError("response_timeout must be > 0");
  if (finish_timeout.count() <= 0) return absl::InvalidArgumentError("finish_timeout must be > 0");
  return absl::OkStatus();
}

absl::StatusOr<CaptureResult> RunCaptureAgent(const CaptureAgentOptions& options, pb::CaptureOpen open,
                                              CaptureSource& source) {
  A3D_RETURN_IF_ERROR(options.Validate());
  if (open.kind() == pb::CAPTURE_KIND_UNSPECIFIED) open.set_kind(source.kind());
  if (open.kind() != source.kind()) {
    return absl::InvalidArgumentError("capture open: kind does not match the source's kind");
  }
  if (open.device().empty()) open.set_device(source.device());
  A3D_ASSIGN_OR_RETURN(std::shared_ptr<grpc::Channel> channel, rpc::MakeChannel(options.channel));
  Agent agent(options, std::move(open), source, std::move(channel));
  return agent.Run();
}

}  // namespace a3d::client

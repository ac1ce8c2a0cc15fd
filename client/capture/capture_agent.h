#pragma once
// The capture agent: streams a CaptureSource to a3d-server over one CaptureService.Stream
// (proto/attention3d/v1/capture.proto), with
//  - backpressure: at most `window` data messages unacknowledged; the agent waits for acks;
//  - resume: on a transient failure (server restart, dropped connection) it reconnects with
//    backoff, reopens with the session_id and resends from committed_seq + 1 out of its
//    buffer of unacknowledged messages, so the server gets every message exactly once;
//  - pacing: --speed realtime sends each message at its device time relative to the first
//    (the recorded speed), --speed fast as fast as the window allows;
//  - compression: gzip (the channel default) for files, gaze and frame timestamps; images
//    and video chunks are sent uncompressed by gRPC because they already are compressed.
// The source is read by its own thread into a bounded buffer, so a live device keeps being
// read while the agent waits for the server (up to `max_buffered_bytes`).
// docs/capture.md describes the protocol as the agent uses it.

#include <chrono>
#include <cstdint>
#include <functional>
#include <string>

#include "absl/status/statusor.h"
#include "attention3d/v1/capture.pb.h"
#include "client/capture/capture_source.h"
#include "proto/rpc/channel.h"

namespace a3d::client {

enum class CaptureSpeed { kRealtime, kFast };

struct CaptureProgress {
  int64_t messages_read = 0;   // from the source
  int64_t messages_sent = 0;   // written to a stream, resends included
  int64_t bytes_sent = 0;
  int64_t committed_seq = 0;   // acknowledged as durable by the server
  int reconnects = 0;
  bool finishing = false;      // finish sent, waiting for the registered capture
};

struct CaptureAgentOptions {
  rpc::ChannelOptions channel;
  int window = 64;                       // unacknowledged data messages at most
  CaptureSpeed speed = CaptureSpeed::kRealtime;
  int64_t max_buffered_bytes = int64_t{512} << 20;  // read ahead of the window (live devices)
  int64_t max_message_bytes = int64_t{4} << 20;     // the server's per-message limit
  // Consecutive failed reconnects (no stream opened) before giving up.
  int max_reconnect_attempts = 20;
  std::chrono::milliseconds max_backoff{5000};
  // No response from the server for this long while waiting for one: the connection is
  // taken as dead and reopened.
  std::chrono::milliseconds response_timeout{60'000};
  // How long the server may take to assemble and register the capture after finish; past
  // it the agent reconnects and sends finish again.
  std::chrono::milliseconds finish_timeout{600'000};
  // Called from the agent's thread after acks and writes (at most every
  // `progress_interval`) and once at the end.
  std::function<void(const CaptureProgress&)> on_progress;
  std::chrono::milliseconds progress_interval{250};

  absl::Status Validate() const;
};

struct CaptureResult {
  std::string session_id;
  pb::CaptureKind kind = pb::CAPTURE_KIND_UNSPECIFIED;
  int64_t scan_id = 0;        // set for scans
  int64_t recording_id = 0;   // set for recordings
  int64_t ingest_job_id = 0;
  int64_t last_seq = 0;       // data messages sent
  CaptureProgress progress;
};

// Streams everything `source` yields, then finishes the session and returns what the
// server registered. `open` carries study_id, name and participant_label; kind and device
// are taken from the source when unset. Errors: the server's (e.g. INVALID_ARGUMENT naming
// the bad message), the source's, or UNAVAILABLE after max_reconnect_attempts.
absl::StatusOr<CaptureResult> RunCaptureAgent(const CaptureAgentOptions& options, pb::CaptureOpen open,
                                              CaptureSource& source);

}  // namespace a3d::client

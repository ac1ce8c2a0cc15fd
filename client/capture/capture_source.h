#pragma once
// Where the capture agent's data messages come from: a scan folder, an ETG recording or a
// live OpenNI2 device. A source yields data messages (CaptureRequest without seq) in the
// order they are to be sent, each with the device-clock time at which it became available,
// which the agent uses for --speed realtime pacing.

#include <cstdint>
#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "attention3d/v1/capture.pb.h"

namespace a3d::client {

namespace pb = ::attention3d::v1;

struct SourceMessage {
  int64_t timestamp_ns = 0;   // device clock; non-decreasing along the source
  pb::CaptureRequest request;  // a data payload; seq is set by the agent
};

class CaptureSource {
 public:
  virtual ~CaptureSource() = default;
  virtual pb::CaptureKind kind() const = 0;
  // CaptureOpen.device: what the data comes from ("replay of DIR", "OpenNI2 PrimeSense ...").
  virtual std::string device() const = 0;
  // The next message; nullopt at the end. An error ends the capture.
  virtual absl::StatusOr<std::optional<SourceMessage>> Next() = 0;
};

}  // namespace a3d::client

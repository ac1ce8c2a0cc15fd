#pragma once
// Decodes a scan's colour (as grey) and depth images on a background thread, a few frames
// ahead of the caller, so PNG decoding overlaps tracking on the other core.

#include <condition_variable>
#include <deque>
#include <mutex>
#include <thread>

#include "absl/status/statusor.h"
#include "core/features/features.h"
#include "core/scan/scan.h"

namespace a3d::slam {

struct DecodedFrame {
  int frame_index = 0;
  features::GrayImage gray;
  features::DepthImage depth;
};

class FrameSource {
 public:
  FrameSource(const RgbdScan& scan, int queue_capacity = 6);
  ~FrameSource();
  FrameSource(const FrameSource&) = delete;
  FrameSource& operator=(const FrameSource&) = delete;

  // The next frame in scan order; OutOfRange after the last one; the decode error (naming
  // the file) when an image cannot be read.
  absl::StatusOr<DecodedFrame> Next();

 private:
  void Run();
  absl::StatusOr<DecodedFrame> Decode(int frame_index) const;

  const RgbdScan& scan_;
  const size_t capacity_;
  std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<absl::StatusOr<DecodedFrame>> queue_;
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace a3d::slam

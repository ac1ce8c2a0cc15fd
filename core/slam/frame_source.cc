#include "core/slam/frame_source.h"

#include "absl/strings/str_cat.h"
#include "core/util/status.h"

namespace a3d::slam {

FrameSource::FrameSource(const RgbdScan& scan, int queue_capacity)
    : scan_(scan), capacity_(static_cast<size_t>(std::max(1, queue_capacity))) {
  thread_ = std::thread([this] { Run(); });
}

FrameSource::~FrameSource() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  changed_.notify_all();
  thread_.join();
}

absl::StatusOr<DecodedFrame> FrameSource::Decode(int frame_index) const {
  const RgbdFrame& frame = scan_.frames[frame_index];
  DecodedFrame decoded;
  decoded.frame_index = frame_index;
  A3D_ASSIGN_OR_RETURN(decoded.gray, features::ReadGrayImage(scan_.root / frame.rgb_path));
  A3D_ASSIGN_OR_RETURN(decoded.depth, features::ReadDepthImage(scan_.root / frame.depth_path, scan_.depth_scale));
  if (decoded.depth.width != decoded.gray.width || decoded.depth.height != decoded.gray.height) {
    return absl::InvalidArgumentError(absl::StrCat(frame.depth_path, ": depth image is ", decoded.depth.width, "x",
                                                   decoded.depth.height, ", colour image ", frame.rgb_path, " is ",
                                                   decoded.gray.width, "x", decoded.gray.height,
                                                   " (the model builder needs registered depth)"));
  }
  return decoded;
}

void FrameSource::Run() {
  for (int index = 0; index < static_cast<int>(scan_.frames.size()); ++index) {
    absl::StatusOr<DecodedFrame> decoded = Decode(index);
    const bool failed = !decoded.ok();
    std::unique_lock<std::mutex> lock(mutex_);
    changed_.wait(lock, [this] { return stop_ || queue_.size() < capacity_; });
    if (stop_) return;
    queue_.push_back(std::move(decoded));
    changed_.notify_all();
    if (failed) return;
  }
  std::lock_guard<std::mutex> lock(mutex_);
  queue_.push_back(absl::OutOfRangeError("end of scan"));
  changed_.notify_all();
}

absl::StatusOr<DecodedFrame> FrameSource::Next() {
  std::unique_lock<std::mutex> lock(mutex_);
  changed_.wait(lock, [this] { return !queue_.empty(); });
  absl::StatusOr<DecodedFrame> front = std::move(queue_.front());
  if (front.ok()) queue_.pop_front();  // errors stay, so every later call sees them too
  else queue_.front() = front.status();
  changed_.notify_all();
  return front;
}

}  // namespace a3d::slam

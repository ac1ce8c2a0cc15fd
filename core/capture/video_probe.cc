#include "core/capture/video_probe.h"

#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include "absl/strings/str_cat.h"
#include "core/util/logging.h"

namespace a3d {
namespace {

std::string FourCcToString(double fourcc_value) {
  const int fourcc = static_cast<int>(fourcc_value);
  std::string text;
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((fourcc >> (8 * i)) & 0xFF);
    if (c >= 32 && c < 127) text.push_back(c);
  }
  return text;
}

// Decodes every frame; a short read against the container's count means truncation.
absl::Status DecodeAll(cv::VideoCapture& capture, const std::filesystem::path& path,
                       int64_t claimed_frames, VideoInfo* info) {
  cv::Mat frame;
  while (capture.read(frame)) {
    info->frame_times_ms.push_back(capture.get(cv::CAP_PROP_POS_MSEC));
  }
  info->frame_count = static_cast<int64_t>(info->frame_times_ms.size());
  info->decoded_all_frames = true;
  if (info->frame_count == 0) {
    return absl::DataLossError(absl::StrCat(path.string(), ": no frame could be decoded"));
  }
  // Containers round their duration; allow one frame of slack before calling it truncated.
  if (claimed_frames > 0 && info->frame_count + 1 < claimed_frames) {
    return absl::DataLossError(absl::StrCat(
        path.string(), ": truncated video: the container announces ", claimed_frames,
        " frames but decoding stops after ", info->frame_count));
  }
  return absl::OkStatus();
}

absl::Status CheckFirstAndLastFrame(cv::VideoCapture& capture, const std::filesystem::path& path,
                                    int64_t claimed_frames) {
  cv::Mat frame;
  if (!capture.read(frame) || frame.empty()) {
    return absl::DataLossError(absl::StrCat(path.string(), ": the first frame cannot be decoded"));
  }
  if (claimed_frames > 1) {
    capture.set(cv::CAP_PROP_POS_FRAMES, static_cast<double>(claimed_frames - 1));
    if (!capture.read(frame) || frame.empty()) {
      return absl::DataLossError(absl::StrCat(
          path.string(), ": truncated video: the container announces ", claimed_frames,
          " frames but the last one cannot be decoded"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<VideoInfo> ProbeVideo(const std::filesystem::path& path,
                                     const VideoProbeOptions& options) {
  if (!std::filesystem::exists(path)) {
    return absl::NotFoundError(absl::StrCat(path.string(), ": video not found"));
  }
  try {
    cv::VideoCapture capture(path.string(), cv::CAP_FFMPEG);
    if (!capture.isOpened()) {
      return absl::DataLossError(absl::StrCat(
          path.string(), ": FFmpeg cannot open the video (truncated, corrupt or not a video)"));
    }
    VideoInfo info;
    info.width = static_cast<int>(capture.get(cv::CAP_PROP_FRAME_WIDTH));
    info.height = static_cast<int>(capture.get(cv::CAP_PROP_FRAME_HEIGHT));
    info.fps = capture.get(cv::CAP_PROP_FPS);
    info.codec = FourCcToString(capture.get(cv::CAP_PROP_FOURCC));
    const double claimed = capture.get(cv::CAP_PROP_FRAME_COUNT);
    const int64_t claimed_frames = std::isfinite(claimed) ? static_cast<int64_t>(claimed) : 0;
    info.frame_count = claimed_frames;
    if (info.width <= 0 || info.height <= 0) {
      return absl::DataLossError(absl::StrCat(path.string(), ": video has no frame size"));
    }
    const absl::Status checked = options.decode_all_frames
                                     ? DecodeAll(capture, path, claimed_frames, &info)
                                     : CheckFirstAndLastFrame(capture, path, claimed_frames);
    if (!checked.ok()) return checked;
    return info;
  } catch (const cv::Exception& error) {
    return absl::DataLossError(absl::StrCat(path.string(), ": OpenCV error: ", error.what()));
  }
}

}  // namespace a3d

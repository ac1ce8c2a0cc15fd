#pragma once
// Reads what a scene video holds, through OpenCV's FFmpeg backend (any codec FFmpeg decodes).

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace a3d {

struct VideoInfo {
  int width = 0;
  int height = 0;
  double fps = 0;               // nominal, from the container
  int64_t frame_count = 0;      // decoded frames when `decoded_all_frames`, else container's
  std::string codec;            // FourCC as text, e.g. "avc1", "FMP4"
  bool decoded_all_frames = false;
  // Presentation times of the frames (ms from stream start), filled when decoding all.
  std::vector<double> frame_times_ms;
};

struct VideoProbeOptions {
  // Decode every frame (exact count, per-frame times, detects truncation anywhere). When
  // false only the first and the last frame the container claims are decoded.
  bool decode_all_frames = false;
};

// NotFound when the file does not exist; DataLoss when FFmpeg cannot open it or it ends
// before the frames its container announces (a truncated download or copy).
absl::StatusOr<VideoInfo> ProbeVideo(const std::filesystem::path& path,
                                     const VideoProbeOptions& options = {});

}  // namespace a3d

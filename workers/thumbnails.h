#pragma once
// Small JPEG previews of scan images and scene-video frames (OpenCV stays in the .cc).

#include <cstdint>
#include <filesystem>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"

namespace a3d::workers {

struct ThumbnailOptions {
  int width_px = 320;    // height follows the aspect ratio
  int jpeg_quality = 85;
};

// `wanted` indexes spread evenly over [0, count): the middles of `wanted` equal parts, so
// the first black frames of a video are not picked. Fewer when count < wanted.
std::vector<int64_t> EvenlySpacedIndexes(int64_t count, int wanted);

// Decodes image `source` (any format OpenCV reads; 16-bit is scaled to 8), scales it and
// writes a JPEG to `target`. DataLoss naming `source` when it does not decode.
absl::Status WriteImageThumbnail(const std::filesystem::path& source, const std::filesystem::path& target,
                                 const ThumbnailOptions& options);

struct VideoFrameThumbnail {
  int64_t frame_index = 0;
  // Gaze point to mark, in pixels of the scene image the gaze refers to.
  std::optional<Eigen::Vector2d> gaze_px;
  std::filesystem::path target;
};

// Seeks to each frame of `video`, marks the gaze (scene_width/height: the size gaze pixels
// refer to; 0 means the video's own) and writes the JPEGs. DataLoss when a frame cannot
// be decoded.
absl::Status WriteVideoThumbnails(const std::filesystem::path& video, const std::vector<VideoFrameThumbnail>& frames,
                                  int scene_width, int scene_height, const ThumbnailOptions& options);

}  // namespace a3d::workers

#include "workers/thumbnails.h"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "absl/strings/str_cat.h"

namespace a3d::workers {
namespace fs = std::filesystem;

namespace {

cv::Mat ToBgr8(const cv::Mat& image) {
  cv::Mat eight = image;
  if (image.depth() == CV_16U) {
    double max_value = 0;
    cv::minMaxLoc(image.reshape(1), nullptr, &max_value);
    image.convertTo(eight, CV_8U, max_value > 0 ? 255.0 / max_value : 1.0);
  } else if (image.depth() != CV_8U) {
    image.convertTo(eight, CV_8U, 255.0);
  }
  cv::Mat bgr;
  if (eight.channels() == 1) {
    cv::cvtColor(eight, bgr, cv::COLOR_GRAY2BGR);
  } else if (eight.channels() == 4) {
    cv::cvtColor(eight, bgr, cv::COLOR_BGRA2BGR);
  } else {
    bgr = eight;
  }
  return bgr;
}

cv::Mat ScaledToWidth(const cv::Mat& image, int width_px) {
  const int height_px = std::max(1, static_cast<int>(std::lround(image.rows * static_cast<double>(width_px) / image.cols)));
  cv::Mat scaled;
  cv::resize(image, scaled, cv::Size(width_px, height_px), 0, 0, cv::INTER_AREA);
  return scaled;
}

absl::Status WriteJpeg(const cv::Mat& image, const fs::path& target, const ThumbnailOptions& options) {
  std::error_code error;
  fs::create_directories(target.parent_path(), error);
  std::vector<uchar> bytes;
  try {
    if (!cv::imencode(".jpg", image, bytes, {cv::IMWRITE_JPEG_QUALITY, options.jpeg_quality})) {
      return absl::InternalError(absl::StrCat(target.string(), ": JPEG encoding failed"));
    }
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat(target.string(), ": JPEG encoding failed: ", e.what()));
  }
  FILE* file = std::fopen(target.c_str(), "wb");
  if (file == nullptr) return absl::PermissionDeniedError(absl::StrCat(target.string(), ": cannot create"));
  const bool written = std::fwrite(bytes.data(), 1, bytes.size(), file) == bytes.size();
  const bool closed = std::fclose(file) == 0;
  if (!written || !closed) return absl::InternalError(absl::StrCat(target.string(), ": write failed"));
  return absl::OkStatus();
}

}  // namespace

std::vector<int64_t> EvenlySpacedIndexes(int64_t count, int wanted) {
  std::vector<int64_t> indexes;
  const int64_t n = std::min<int64_t>(count, std::max(0, wanted));
  for (int64_t k = 0; k < n; ++k) indexes.push_back((2 * k + 1) * count / (2 * n));
  return indexes;
}

absl::Status WriteImageThumbnail(const fs::path& source, const fs::path& target, const ThumbnailOptions& options) {
  cv::Mat image;
  try {
    image = cv::imread(source.string(), cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return absl::DataLossError(absl::StrCat(source.string(), ": cannot decode image: ", e.what()));
  }
  if (image.empty()) return absl::DataLossError(absl::StrCat(source.string(), ": cannot decode image"));
  return WriteJpeg(ScaledToWidth(ToBgr8(image), options.width_px), target, options);
}

absl::Status WriteVideoThumbnails(const fs::path& video, const std::vector<VideoFrameThumbnail>& frames,
                                  int scene_width, int scene_height, const ThumbnailOptions& options) {
  cv::VideoCapture capture;
  try {
    capture.open(video.string(), cv::CAP_FFMPEG);
  } catch (const cv::Exception& e) {
    return absl::DataLossError(absl::StrCat(video.string(), ": cannot open video: ", e.what()));
  }
  if (!capture.isOpened()) return absl::DataLossError(absl::StrCat(video.string(), ": cannot open video"));
  for (const VideoFrameThumbnail& frame : frames) {
    cv::Mat image;
    bool read = false;
    try {
      read = capture.set(cv::CAP_PROP_POS_FRAMES, static_cast<double>(frame.frame_index)) && capture.read(image);
    } catch (const cv::Exception& e) {
      read = false;
    }
    if (!read || image.empty()) {
      return absl::DataLossError(absl::StrCat(video.string(), ": cannot decode frame ", frame.frame_index));
    }
    cv::Mat thumbnail = ScaledToWidth(ToBgr8(image), options.width_px);
    if (frame.gaze_px) {
      // Gaze pixels refer to the scene image; the thumbnail scales that image.
      const double scale_x = static_cast<double>(thumbnail.cols) / (scene_width > 0 ? scene_width : image.cols);
      const double scale_y = static_cast<double>(thumbnail.rows) / (scene_height > 0 ? scene_height : image.rows);
      // Pixel (0,0) is the centre of the top-left pixel: shift to corner coordinates to scale.
      const cv::Point2d p((frame.gaze_px->x() + 0.5) * scale_x - 0.5, (frame.gaze_px->y() + 0.5) * scale_y - 0.5);
      const int radius = std::max(4, thumbnail.cols / 40);
      cv::circle(thumbnail, cv::Point(static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y))), radius,
                 cv::Scalar(0, 0, 255), 2, cv::LINE_AA);
    }
    const absl::Status status = WriteJpeg(thumbnail, frame.target, options);
    if (!status.ok()) return status;
  }
  return absl::OkStatus();
}

}  // namespace a3d::workers

#include "core/features/features.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <system_error>

#include "absl/strings/str_cat.h"
#include "core/util/logging.h"
#include "core/util/status.h"

namespace a3d::features {
namespace {

absl::Status CheckReadable(const std::filesystem::path& path) {
  std::error_code error;
  if (!std::filesystem::is_regular_file(path, error)) {
    return absl::NotFoundError(absl::StrCat(path.string(), ": no such file"));
  }
  return absl::OkStatus();
}

// cv::imread never throws for unreadable data, but its codecs can; both end up here.
absl::StatusOr<cv::Mat> ImreadOrError(const std::filesystem::path& path, int flags) {
  if (absl::Status status = CheckReadable(path); !status.ok()) return status;
  cv::Mat image;
  try {
    image = cv::imread(path.string(), flags);
  } catch (const cv::Exception& e) {
    return absl::DataLossError(absl::StrCat(path.string(), ": cannot decode image: ", e.what()));
  }
  if (image.empty()) {
    return absl::DataLossError(
        absl::StrCat(path.string(), ": cannot decode image (not an image or corrupt)"));
  }
  return image;
}

absl::Status CheckImageSize(int width, int height, size_t buffer_size, std::string_view what) {
  if (width <= 0 || height <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(ToAbsl(what), " is empty (", width, "x", height, ")"));
  }
  if (buffer_size != static_cast<size_t>(width) * height) {
    return absl::InvalidArgumentError(absl::StrCat(ToAbsl(what), " is ", width, "x", height,
                                                   " but holds ", buffer_size, " values"));
  }
  return absl::OkStatus();
}

absl::Status ValidateSiftOptions(const SiftOptions& options) {
  if (options.octave_layers < 1 || options.sigma <= 0 || options.contrast_threshold < 0 ||
      options.edge_threshold <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("SIFT options out of range: octave_layers ", options.octave_layers, ", sigma ",
                     options.sigma, ", contrast_threshold ", options.contrast_threshold,
                     ", edge_threshold ", options.edge_threshold));
  }
  return absl::OkStatus();
}

// OpenCV packs the octave as `octave | layer << 8 | sub-layer << 16`, the octave being a
// signed byte: -1 is the up-sampled first octave (pixels at half size), 0 the input image.
int UnpackOctave(int packed_octave) {
  const int octave = packed_octave & 255;
  return octave < 128 ? octave : octave - 256;
}

// OpenCV's retainBest keeps ties at the cut, so more than `max_features` can come back; this
// also orders the keypoints strongest first, which callers may rely on to take a prefix.
std::vector<int> StrongestFirst(const std::vector<cv::KeyPoint>& keypoints, int max_features) {
  std::vector<int> order(keypoints.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return keypoints[a].response > keypoints[b].response; });
  if (max_features > 0 && static_cast<int>(order.size()) > max_features) order.resize(max_features);
  return order;
}

Keypoint ToKeypoint(const cv::KeyPoint& cv_keypoint) {
  Keypoint keypoint;
  keypoint.pixel = Eigen::Vector2f(cv_keypoint.pt.x, cv_keypoint.pt.y);
  keypoint.size = cv_keypoint.size;
  keypoint.angle_deg = cv_keypoint.angle;
  keypoint.response = cv_keypoint.response;
  keypoint.octave = UnpackOctave(cv_keypoint.octave);
  return keypoint;
}

bool ValidDepth(float depth_m) { return std::isfinite(depth_m) && depth_m > 0; }

cv::Mat WrapDescriptors(const Descriptors& descriptors) {
  // cv::Mat does not modify the rows it reads here; the const_cast only satisfies its API.
  return cv::Mat(static_cast<int>(descriptors.rows()), 128, CV_8U,
                 const_cast<uint8_t*>(descriptors.data()));
}

}  // namespace

absl::StatusOr<RgbImage> ReadRgbImage(const std::filesystem::path& path) {
  auto bgr_or = ImreadOrError(path, cv::IMREAD_COLOR);
  if (!bgr_or.ok()) return bgr_or.status();
  const cv::Mat& bgr = *bgr_or;
  RgbImage image;
  image.width = bgr.cols;
  image.height = bgr.rows;
  image.rgb.resize(3 * static_cast<size_t>(bgr.cols) * bgr.rows);
  try {
    cv::Mat rgb(bgr.rows, bgr.cols, CV_8UC3, image.rgb.data());  // writes into image.rgb
    cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  } catch (const cv::Exception& e) {
    return absl::DataLossError(absl::StrCat(path.string(), ": cannot convert image to RGB: ", e.what()));
  }
  return image;
}

absl::StatusOr<GrayImage> ReadGrayImage(const std::filesystem::path& path) {
  auto image_or = ImreadOrError(path, cv::IMREAD_GRAYSCALE);
  if (!image_or.ok()) return image_or.status();
  const cv::Mat& image = *image_or;
  GrayImage gray;
  gray.width = image.cols;
  gray.height = image.rows;
  gray.pixels.resize(static_cast<size_t>(image.cols) * image.rows);
  for (int y = 0; y < image.rows; ++y) {
    std::memcpy(gray.pixels.data() + static_cast<size_t>(y) * image.cols, image.ptr<uint8_t>(y),
                image.cols);
  }
  return gray;
}

absl::StatusOr<DepthImage> ReadDepthImage(const std::filesystem::path& path, double depth_scale) {
  if (!(depth_scale > 0) || !std::isfinite(depth_scale)) {
    return absl::InvalidArgumentError(
        absl::StrCat(path.string(), ": depth_scale must be positive, got ", depth_scale));
  }
  // ANYCOLOR keeps the channels as stored so that a colour file is reported, not silently
  // converted to grey and taken for depth.
  auto image_or = ImreadOrError(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
  if (!image_or.ok()) return image_or.status();
  const cv::Mat& image = *image_or;
  if (image.type() != CV_16UC1) {
    return absl::InvalidArgumentError(
        absl::StrCat(path.string(), ": depth image must be 16-bit single channel (CV_16UC1), got ",
                     cv::typeToString(image.type())));
  }
  DepthImage depth;
  depth.width = image.cols;
  depth.height = image.rows;
  depth.depth_m.resize(static_cast<size_t>(image.cols) * image.rows);
  const double metres_per_unit = 1.0 / depth_scale;
  for (int y = 0; y < image.rows; ++y) {
    const uint16_t* row = image.ptr<uint16_t>(y);
    float* out = depth.depth_m.data() + static_cast<size_t>(y) * image.cols;
    for (int x = 0; x < image.cols; ++x) out[x] = static_cast<float>(row[x] * metres_per_unit);
  }
  return depth;
}

float SampleDepth(const DepthImage& depth, const Eigen::Vector2f& pixel,
                  const SiftOptions& options) {
  if (!std::isfinite(pixel.x()) || !std::isfinite(pixel.y())) return 0;
  const long x = std::lround(pixel.x());
  const long y = std::lround(pixel.y());
  if (x < 0 || y < 0 || x >= depth.width || y >= depth.height) return 0;
  const float centre = depth.at(static_cast<int>(x), static_cast<int>(y));
  if (!ValidDepth(centre) || centre < options.min_depth_m || centre > options.max_depth_m) return 0;
  const double max_difference = options.max_depth_edge_ratio * centre;
  for (long ny = std::max(0L, y - 1); ny <= std::min<long>(depth.height - 1, y + 1); ++ny) {
    for (long nx = std::max(0L, x - 1); nx <= std::min<long>(depth.width - 1, x + 1); ++nx) {
      const float neighbour = depth.at(static_cast<int>(nx), static_cast<int>(ny));
      // Holes next to a keypoint are common on real sensors and say nothing about an edge.
      if (ValidDepth(neighbour) && std::abs(neighbour - centre) > max_difference) return 0;
    }
  }
  return centre;
}

absl::StatusOr<FrameFeatures> ExtractSift(const GrayImage& image, const DepthImage* depth,
                                          const SiftOptions& options) {
  if (absl::Status status = CheckImageSize(image.width, image.height, image.pixels.size(), "image");
      !status.ok()) {
    return status;
  }
  if (depth != nullptr) {
    if (absl::Status status =
            CheckImageSize(depth->width, depth->height, depth->depth_m.size(), "depth image");
        !status.ok()) {
      return status;
    }
    if (depth->width != image.width || depth->height != image.height) {
      return absl::InvalidArgumentError(absl::StrCat("depth image is ", depth->width, "x",
                                                     depth->height, " but the image is ",
                                                     image.width, "x", image.height));
    }
  }
  if (absl::Status status = ValidateSiftOptions(options); !status.ok()) return status;

  // SIFT only reads the image; wrapping avoids a copy of every frame.
  const cv::Mat mat(image.height, image.width, CV_8UC1, const_cast<uint8_t*>(image.pixels.data()));
  std::vector<cv::KeyPoint> cv_keypoints;
  cv::Mat cv_descriptors;
  try {
    cv::Ptr<cv::SIFT> sift =
        cv::SIFT::create(std::max(0, options.max_features), options.octave_layers,
                         options.contrast_threshold, options.edge_threshold, options.sigma, CV_8U);
    sift->detectAndCompute(mat, cv::noArray(), cv_keypoints, cv_descriptors);
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat("OpenCV SIFT failed on a ", image.width, "x",
                                            image.height, " image: ", e.what()));
  }
  if (!cv_keypoints.empty() && (cv_descriptors.type() != CV_8UC1 || cv_descriptors.cols != 128 ||
                                cv_descriptors.rows != static_cast<int>(cv_keypoints.size()))) {
    return absl::InternalError(absl::StrCat("OpenCV SIFT returned ", cv_descriptors.rows, "x",
                                            cv_descriptors.cols, " descriptors of type ",
                                            cv::typeToString(cv_descriptors.type()), " for ",
                                            cv_keypoints.size(), " keypoints"));
  }

  const std::vector<int> order = StrongestFirst(cv_keypoints, options.max_features);
  FrameFeatures features;
  features.keypoints.reserve(order.size());
  features.descriptors.resize(static_cast<Eigen::Index>(order.size()), 128);
  for (size_t i = 0; i < order.size(); ++i) {
    Keypoint keypoint = ToKeypoint(cv_keypoints[order[i]]);
    if (depth != nullptr) keypoint.depth_m = SampleDepth(*depth, keypoint.pixel, options);
    features.keypoints.push_back(keypoint);
    std::memcpy(features.descriptors.row(static_cast<Eigen::Index>(i)).data(),
                cv_descriptors.ptr<uint8_t>(order[i]), 128);
  }
  return features;
}

int DescriptorDistanceSquared(const uint8_t* a, const uint8_t* b) {
  // A fixed-length plain loop: GCC vectorises it at -O2 (psubw/pmaddwd), no intrinsics needed.
  int sum = 0;
  for (int i = 0; i < 128; ++i) {
    const int difference = static_cast<int>(a[i]) - static_cast<int>(b[i]);
    sum += difference * difference;
  }
  return sum;
}

std::vector<DescriptorMatch> MatchDescriptors(const Descriptors& query, const Descriptors& train,
                                              double ratio, bool cross_check) {
  std::vector<DescriptorMatch> matches;
  if (query.rows() == 0 || train.rows() == 0) return matches;
  std::vector<std::vector<cv::DMatch>> knn;
  std::vector<cv::DMatch> reverse;
  try {
    // OpenCV computes L2 on 8-bit rows directly, but its float path is vectorised: on
    // 1500 x 1500 SIFT rows the float copy + match took 46 ms against 186 ms for 8-bit.
    cv::Mat query_float, train_float;
    WrapDescriptors(query).convertTo(query_float, CV_32F);
    WrapDescriptors(train).convertTo(train_float, CV_32F);
    cv::BFMatcher matcher(cv::NORM_L2, /*crossCheck=*/false);
    matcher.knnMatch(query_float, train_float, knn, 2);
    if (cross_check) matcher.match(train_float, query_float, reverse);
  } catch (const cv::Exception& e) {
    A3D_LOG_ERROR("MatchDescriptors: OpenCV BFMatcher failed ({} x {} rows): {}", query.rows(),
                  train.rows(), e.what());
    return {};
  }
  std::vector<int> nearest_query_of_train(static_cast<size_t>(train.rows()), -1);
  for (const cv::DMatch& match : reverse) nearest_query_of_train[match.queryIdx] = match.trainIdx;

  for (const std::vector<cv::DMatch>& candidates : knn) {
    if (candidates.empty()) continue;
    const cv::DMatch& best = candidates[0];
    // With a single train row there is no second neighbour to compare against; the match
    // is kept (the ratio test has nothing to reject it on).
    if (candidates.size() > 1 && !(best.distance < ratio * candidates[1].distance)) continue;
    if (cross_check && nearest_query_of_train[best.trainIdx] != best.queryIdx) continue;
    matches.push_back({best.queryIdx, best.trainIdx, best.distance});
  }
  return matches;
}

}  // namespace a3d::features

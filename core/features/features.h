#pragma once
// SIFT keypoints and descriptors (OpenCV's SIFT) with depth from the registered depth
// image, and descriptor matching. OpenCV stays in the .cc: images come in as plain buffers.
//
// Descriptors are OpenCV's SIFT descriptors stored as 8-bit values (OpenCV's CV_8U
// descriptor type: the float descriptor scaled by 512 and saturated), one row of 128 per
// keypoint, so a keyframe's descriptors cost 128 bytes each.

#include <cstdint>
#include <filesystem>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"

namespace a3d::features {

using Descriptors = Eigen::Matrix<uint8_t, Eigen::Dynamic, 128, Eigen::RowMajor>;

// 8-bit grey image, row-major, no padding.
struct GrayImage {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> pixels;
  uint8_t at(int x, int y) const { return pixels[static_cast<size_t>(y) * width + x]; }
};

// Depth in metres, row-major; 0 where the sensor gave no value.
struct DepthImage {
  int width = 0;
  int height = 0;
  std::vector<float> depth_m;
  float at(int x, int y) const { return depth_m[static_cast<size_t>(y) * width + x]; }
};

// 8-bit RGB, row-major, no padding.
struct RgbImage {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;  // 3 bytes per pixel
};

// Reads a colour PNG/JPEG as RGB. NotFound / DataLoss naming the file.
absl::StatusOr<RgbImage> ReadRgbImage(const std::filesystem::path& path);
// Reads a colour or grey image (PNG, JPEG, ...) as grey. NotFound / DataLoss naming the file.
absl::StatusOr<GrayImage> ReadGrayImage(const std::filesystem::path& path);
// Reads a 16-bit depth PNG; `depth_scale` is units per metre (TUM 5000, millimetres 1000).
absl::StatusOr<DepthImage> ReadDepthImage(const std::filesystem::path& path, double depth_scale);

struct Keypoint {
  Eigen::Vector2f pixel = Eigen::Vector2f::Zero();  // OpenCV convention, (0,0) = centre of top-left pixel
  float size = 0;      // diameter of the meaningful neighbourhood, pixels
  float angle_deg = 0;
  float response = 0;
  int octave = 0;
  float depth_m = 0;   // from the depth image; 0 when invalid or on a depth edge
};

struct FrameFeatures {
  std::vector<Keypoint> keypoints;
  Descriptors descriptors;  // one row per keypoint
};

struct SiftOptions {
  int max_features = 1500;          // strongest by response
  int octave_layers = 3;
  double contrast_threshold = 0.04;
  double edge_threshold = 10;
  double sigma = 1.6;
  // Depth sampling: the depth at the rounded keypoint pixel is kept only when every valid
  // depth in the 3x3 neighbourhood lies within `max_depth_edge_ratio` of it (keypoints on
  // depth discontinuities get depth 0) and it lies in [min_depth_m, max_depth_m].
  double max_depth_edge_ratio = 0.03;
  double min_depth_m = 0.2;
  double max_depth_m = 8.0;
};

// SIFT on `image`; depth sampled from `depth` when given (same size as image).
absl::StatusOr<FrameFeatures> ExtractSift(const GrayImage& image, const DepthImage* depth,
                                          const SiftOptions& options);

// Depth at a pixel with the edge test of SiftOptions; 0 when invalid.
float SampleDepth(const DepthImage& depth, const Eigen::Vector2f& pixel, const SiftOptions& options);

// Squared L2 distance between two 128-byte descriptors.
int DescriptorDistanceSquared(const uint8_t* a, const uint8_t* b);

struct DescriptorMatch {
  int query = 0;  // row in the query descriptors
  int train = 0;  // row in the train descriptors
  float distance = 0;
};

// Nearest neighbour of every query row among the train rows, kept when the nearest is closer
// than `ratio` times the second nearest (Lowe's ratio test) and, with `cross_check`, the
// query row is also the train row's nearest. Brute force (OpenCV BFMatcher, L2).
std::vector<DescriptorMatch> MatchDescriptors(const Descriptors& query, const Descriptors& train,
                                              double ratio = 0.8, bool cross_check = false);

}  // namespace a3d::features

#pragma once
// Test prints for the ROI tests: blurred random blobs, seeded, stretched to the full grey
// range (a package front with texture at the blur's scale).

#include <cstdint>
#include <random>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "core/features/features.h"

namespace a3d::roi::testing {

inline features::GrayImage BlurredBlobs(int width, int height, uint32_t seed, double blur_sigma_px) {
  cv::Mat image(height, width, CV_8UC1);
  std::mt19937 rng(seed);  // cv::RNG's streams for nearby seeds are correlated
  std::uniform_int_distribution<int> value(0, 255);
  for (int i = 0; i < width * height; ++i) image.data[i] = static_cast<uint8_t>(value(rng));
  cv::GaussianBlur(image, image, cv::Size(0, 0), blur_sigma_px);
  cv::normalize(image, image, 0, 255, cv::NORM_MINMAX);
  features::GrayImage out{width, height, {}};
  out.pixels.assign(image.data, image.data + image.total());
  return out;
}

}  // namespace a3d::roi::testing

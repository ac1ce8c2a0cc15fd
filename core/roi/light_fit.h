#pragma once
// The light between a reference's colours and a frame's, for the look-alike contests of
// roi_detection.cc and front_proposals.cc: one gain and offset, the same for all channels,
// so brightness and contrast are absorbed but a hue shift is not. Header-only: the two
// contests live in modules that do not depend on each other.

#include <algorithm>
#include <cstdint>

#include <opencv2/core.hpp>

namespace a3d::roi {

struct LightFit {
  double gain = 1.0;
  double offset = 0.0;
};

// Sums of the reference's values u and the observed ones v over every channel of the pixels
// where `mask` (CV_8UC1) is at least `min_mask`; both images CV_8UC3 of the mask's size.
// Shared with roi_detection.cc's appearance correlation.
struct RgbPairSums {
  double n = 0, su = 0, sv = 0, suu = 0, svv = 0, suv = 0;
};

inline RgbPairSums SumRgbPairs(const cv::Mat& reference_rgb, const cv::Mat& observed_rgb, const cv::Mat& mask,
                               uint8_t min_mask = 1) {
  RgbPairSums sums;
  for (int y = 0; y < reference_rgb.rows; ++y) {
    const uint8_t* m = mask.ptr<uint8_t>(y);
    const cv::Vec3b* pr = reference_rgb.ptr<cv::Vec3b>(y);
    const cv::Vec3b* po = observed_rgb.ptr<cv::Vec3b>(y);
    for (int x = 0; x < reference_rgb.cols; ++x) {
      if (m[x] < min_mask) continue;
      for (int c = 0; c < 3; ++c) {
        const double u = pr[x][c], v = po[x][c];
        sums.n += 1;
        sums.su += u;
        sums.sv += v;
        sums.suu += u * u;
        sums.svv += v * v;
        sums.suv += u * v;
      }
    }
  }
  return sums;
}

// Least squares over the pixels where `mask` (CV_8UC1) is non-zero and all channels:
// observed ~ gain * reference + offset. Both images CV_8UC3 of the mask's size.
inline LightFit FitLight(const cv::Mat& reference_rgb, const cv::Mat& observed_rgb, const cv::Mat& mask) {
  const RgbPairSums s = SumRgbPairs(reference_rgb, observed_rgb, mask);
  LightFit fit;
  const double var = s.suu - s.su * s.su / std::max(s.n, 1.0);
  fit.gain = var > 1e-9 ? (s.suv - s.su * s.sv / s.n) / var : 1.0;
  fit.offset = s.n > 0 ? (s.sv - fit.gain * s.su) / s.n : 0.0;
  return fit;
}

}  // namespace a3d::roi

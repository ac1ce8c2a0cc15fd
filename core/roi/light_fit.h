#pragma once
// The light between a reference's colours and a frame's, for the look-alike contests of
// roi_detection.cc and front_proposals.cc: one gain and offset, the same for all channels,
// so brightness and contrast are absorbed but a hue shift is not. Header-only: the two
// contests live in modules that do not depend on each other.

#include <algorithm>

#include <opencv2/core.hpp>

namespace a3d::roi {

struct LightFit {
  double gain = 1.0;
  double offset = 0.0;
};

// Least squares over the pixels where `mask` (CV_8UC1) is non-zero and all channels:
// observed ~ gain * reference + offset. Both images CV_8UC3 of the mask's size.
inline LightFit FitLight(const cv::Mat& reference_rgb, const cv::Mat& observed_rgb, const cv::Mat& mask) {
  double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (int y = 0; y < reference_rgb.rows; ++y) {
    const uint8_t* m = mask.ptr<uint8_t>(y);
    const cv::Vec3b* pr = reference_rgb.ptr<cv::Vec3b>(y);
    const cv::Vec3b* po = observed_rgb.ptr<cv::Vec3b>(y);
    for (int x = 0; x < reference_rgb.cols; ++x) {
      if (!m[x]) continue;
      for (int c = 0; c < 3; ++c) {
        const double u = pr[x][c], v = po[x][c];
        n += 1;
        sx += u;
        sy += v;
        sxx += u * u;
        sxy += u * v;
      }
    }
  }
  LightFit fit;
  const double var = sxx - sx * sx / std::max(n, 1.0);
  fit.gain = var > 1e-9 ? (sxy - sx * sy / n) / var : 1.0;
  fit.offset = n > 0 ? (sy - fit.gain * sx) / n : 0.0;
  return fit;
}

}  // namespace a3d::roi

#include "core/sim/depth_model.h"

#include <cmath>
#include <random>

namespace a3d::sim {
namespace {

bool IsDepthEdge(const cv::Mat& depth, int r, int c, double fraction) {
  const float z = depth.at<float>(r, c);
  const int dr[] = {-1, 1, 0, 0}, dc[] = {0, 0, -1, 1};
  for (int k = 0; k < 4; ++k) {
    const int rr = r + dr[k], cc = c + dc[k];
    if (rr < 0 || cc < 0 || rr >= depth.rows || cc >= depth.cols) continue;
    const float other = depth.at<float>(rr, cc);
    if (other <= 0 || std::abs(other - z) > fraction * z) return true;
  }
  return false;
}

// Noise, then the sensor's disparity quantization: z -> f b / z -> steps -> back to z.
double MeasureDepth(double z, const DepthSensorOptions& o, std::mt19937& rng) {
  std::normal_distribution<double> noise(0.0, o.noise_a_m + o.noise_b_m * (z - 0.4) * (z - 0.4));
  const double noisy = z + noise(rng);
  const double disparity = o.focal_px * o.baseline_m / noisy;
  const double quantized = std::round(disparity / o.disparity_step_px) * o.disparity_step_px;
  return quantized > 0 ? o.focal_px * o.baseline_m / quantized : 0.0;
}

}  // namespace

absl::Status DepthSensorOptions::Validate() const {
  if (!(min_range_m > 0 && max_range_m > min_range_m)) return absl::InvalidArgumentError("depth range must satisfy 0 < min < max");
  if (!(focal_px > 0 && baseline_m > 0 && disparity_step_px > 0)) return absl::InvalidArgumentError("depth sensor focal, baseline and disparity step must be > 0");
  if (noise_a_m < 0 || noise_b_m < 0) return absl::InvalidArgumentError("depth noise must be >= 0");
  if (!(depth_scale > 0)) return absl::InvalidArgumentError("depth_scale must be > 0");
  if (max_range_m * depth_scale > 65535) return absl::InvalidArgumentError("max_range_m x depth_scale exceeds 16 bits");
  return absl::OkStatus();
}

cv::Mat SimulateDepthSensor(const cv::Mat& ideal_depth_m, const cv::Mat& cos_incidence,
                            const DepthSensorOptions& options, uint32_t seed) {
  std::mt19937 rng(seed);
  std::bernoulli_distribution edge_drop(options.edge_dropout);
  cv::Mat out(ideal_depth_m.size(), CV_16U, cv::Scalar(0));
  for (int r = 0; r < ideal_depth_m.rows; ++r) {
    for (int c = 0; c < ideal_depth_m.cols; ++c) {
      const double z = ideal_depth_m.at<float>(r, c);
      if (z < options.min_range_m || z > options.max_range_m) continue;
      if (cos_incidence.at<float>(r, c) < options.grazing_cos_min) continue;
      if (IsDepthEdge(ideal_depth_m, r, c, options.edge_jump_fraction) && edge_drop(rng)) continue;
      const double measured = MeasureDepth(z, options, rng);
      if (measured <= 0) continue;
      out.at<uint16_t>(r, c) = static_cast<uint16_t>(std::min(65535.0, std::round(measured * options.depth_scale)));
    }
  }
  return out;
}

}  // namespace a3d::sim

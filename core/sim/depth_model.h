#pragma once
// A Kinect / Xtion-like structured-light depth sensor applied to ideal rendered depth.

#include <cstdint>

#include <opencv2/core.hpp>

#include "absl/status/status.h"

namespace a3d::sim {

struct DepthSensorOptions {
  double min_range_m = 0.5;
  double max_range_m = 4.5;
  double focal_px = 580.0;          // disparity is measured at this focal length
  double baseline_m = 0.075;        // projector-camera baseline
  double disparity_step_px = 0.125; // 1/8 px sub-pixel disparity quantization
  // Axial noise sigma(z) = a + b (z - 0.4)^2 metres (Nguyen, Izadi, Lovell 2012, Kinect v1).
  double noise_a_m = 0.0012;
  double noise_b_m = 0.0019;
  double grazing_cos_min = 0.2;     // no return below this |cos(incidence)| (~78 degrees)
  double edge_jump_fraction = 0.05; // a 4-neighbour this much nearer/farther marks a depth edge
  double edge_dropout = 0.7;        // probability that a depth-edge pixel has no return
  double depth_scale = 5000.0;      // output units per metre (TUM)
  absl::Status Validate() const;
};

// `ideal_depth_m` (CV_32F z-depth, 0 = nothing hit) and `cos_incidence` (CV_32F) to a
// CV_16U depth image in `depth_scale` units per metre, 0 = no measurement.
cv::Mat SimulateDepthSensor(const cv::Mat& ideal_depth_m, const cv::Mat& cos_incidence,
                            const DepthSensorOptions& options, uint32_t seed);

}  // namespace a3d::sim

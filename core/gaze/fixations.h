#pragma once
// Fixation detection on gaze directions in world coordinates (issue 7, map-gaze). Because
// the 3D mapping gives the gaze ray in the world, a fixation held while the head turns (the
// eyes counter-rotating, vestibulo-ocular reflex) is one steady world direction, and is not
// broken apart as it would be in scene-camera pixels.
//   - I-VT, as in Tobii's I-VT fixation filter, with its defaults: gap fill-in up to 75 ms,
//     velocity over a 20 ms window, 30 deg/s threshold, merge of adjacent fixations (at most
//     75 ms and 0.5 deg apart), fixations under 60 ms discarded.
//   - I-DT, as in Pupil's fixation detector, with its defaults: dispersion at most 1.5 deg
//     (largest angle between any two directions of the window), 80-220 ms long; a longer
//     steady stretch comes out as consecutive fixations of at most 220 ms.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace a3d::gaze {

struct DirectionSample {
  int64_t timestamp_ns = 0;
  bool valid = false;
  Eigen::Vector3d direction_world = Eigen::Vector3d::Zero();  // unit; ignored when !valid
};

struct Fixation {
  int first_sample = 0;  // indices into the samples, inclusive
  int last_sample = 0;
  int64_t start_ns = 0;
  int64_t end_ns = 0;
  Eigen::Vector3d mean_direction_world = Eigen::Vector3d::Zero();  // unit
  double duration_ms() const { return 1e-6 * static_cast<double>(end_ns - start_ns); }
};

struct IvtOptions {
  double max_gap_fill_ms = 75;       // invalid stretches up to this long are interpolated
  double velocity_window_ms = 20;    // velocity from the samples this far apart (centred)
  double velocity_threshold_deg_s = 30;
  bool merge_adjacent = true;
  double merge_max_gap_ms = 75;
  double merge_max_angle_deg = 0.5;
  double min_duration_ms = 60;
};

struct IdtOptions {
  double max_dispersion_deg = 1.5;
  double min_duration_ms = 80;
  double max_duration_ms = 220;
};

// Samples in increasing time order; fixations in time order.
std::vector<Fixation> DetectFixationsIvt(const std::vector<DirectionSample>& samples, const IvtOptions& options);
std::vector<Fixation> DetectFixationsIdt(const std::vector<DirectionSample>& samples, const IdtOptions& options);

// Angle between two directions in degrees (robust near 0 and 180).
double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b);

}  // namespace a3d::gaze

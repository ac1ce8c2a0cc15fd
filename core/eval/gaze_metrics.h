#pragma once
// Errors of mapped 3D gaze points against the true ones (docs/evaluation.md, "Gaze"):
// angular error = the angle, seen from the true eye position, between the mapped and the
// true 3D gaze point; Euclidean error = their distance. Both over samples where both
// points exist and the true event is not a blink. Samples are joined by timestamp_ns.

#include <cstdint>
#include <vector>

#include "core/eval/alignment.h"
#include "core/eval/result_tables.h"

namespace a3d {

struct GazeErrors {
  int64_t true_samples = 0;        // rows of gaze_truth.csv
  int64_t true_hits = 0;           // non-blink samples whose true ray hits the scene
  int64_t result_samples = 0;      // rows of gaze_hits.csv
  int64_t result_unmatched = 0;    // result rows with no true sample of the same timestamp
  // Over non-blink true samples that have a result row: result roi_id == true roi_id.
  int64_t roi_compared = 0;
  int64_t roi_agreeing = 0;
  // One entry per true hit that has a mapped point.
  std::vector<double> angular_error_deg;
  std::vector<double> euclidean_error_m;

  // Pools another participant's errors into these.
  void Add(const GazeErrors& other);
};

// `truth_from_results` maps result points into the true world frame (identity when the
// results are already in it).
GazeErrors ComputeGazeErrors(const std::vector<GazeTruthSample>& truth,
                             const std::vector<GazeHit>& results,
                             const SimilarityTransform& truth_from_results = {});

// Angle in degrees at `p_eye` between the directions to `p_a` and `p_b` (0 when either
// coincides with the eye).
double AngleSeenFromDeg(const Eigen::Vector3d& p_eye, const Eigen::Vector3d& p_a,
                        const Eigen::Vector3d& p_b);

}  // namespace a3d

// a3d-eval: scores pipeline results against a synthetic data set's ground truth.
//   a3d-eval --data D --results OUT                    prints one JSON object on stdout
//   a3d-eval --data D --write-groundtruth-results OUT  writes the truth in the results layout
// Exit status: 0 success, 1 bad input or failure (the message names the file and line),
// 2 usage error. Metric definitions: docs/evaluation.md.

#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "core/eval/evaluate.h"
#include "core/util/logging.h"

namespace {

int Fail(const absl::Status& status) {
  std::cerr << "a3d-eval: error: " << status.message() << "\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  a3d::InitLoggingFromEnvironment();
  CLI::App app{"Score Attention3D pipeline results against synthetic ground truth"};
  std::string data_dir;
  std::string results_dir;
  std::string write_truth_dir;
  bool no_align = false;
  a3d::EvaluationOptions options;
  app.add_option("--data", data_dir, "Data set folder D (with D/groundtruth)")->required();
  CLI::Option* results = app.add_option("--results", results_dir, "Results folder OUT to score");
  CLI::Option* write = app.add_option("--write-groundtruth-results", write_truth_dir,
                                      "Write the ground truth in the results layout into this folder");
  results->excludes(write);
  app.add_flag("--estimate-scale", options.trajectory.estimate_scale,
               "Align trajectories with a similarity (scale too), for monocular SLAM");
  app.add_flag("--no-align", no_align,
               "Take the results to be in the true world frame (no SLAM-trajectory alignment)");
  app.add_option("--rpe-distance-m", options.trajectory.rpe_distance_m,
                 "True path length between the poses of an RPE pair")->capture_default_str();
  app.add_option("--mesh-sample-spacing-m", options.mesh.sample_spacing_m,
                 "Spacing of the true-surface samples for completeness")->capture_default_str();
  app.add_option("--completeness-threshold-m", options.mesh.completeness_threshold_m,
                 "A true sample within this distance of the reconstruction is covered")
      ->capture_default_str();
  std::string completeness_surface = "observed";
  app.add_option("--completeness-surface", completeness_surface,
                 "Reference of mesh completeness: 'observed' (the true surface the scan's depth "
                 "sensor returned, from the true scan poses) or 'visible-faces' (scene.ply's face flags)")
      ->check(CLI::IsMember({"observed", "visible-faces"}))
      ->capture_default_str();
  app.add_option("--observed-frame-stride", options.observed_surface.frame_stride,
                 "Every n-th true scan pose is cast for the observed surface")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--observed-cell-m", options.observed_surface.cell_size_m,
                 "Cell size of the observed surface's depth returns")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--mesh-uncovered-out", options.uncovered_samples_ply,
                 "Write the true-surface samples the mesh misses to this PLY (points)");
  app.add_option("--roi2d-min-iou", options.roi2d.min_iou,
                 "IoU from which a 2D detection is a true positive")->capture_default_str();
  try {
    app.parse(argc, argv);
    if (results->count() == 0 && write->count() == 0) {
      throw CLI::RequiredError("--results or --write-groundtruth-results");
    }
  } catch (const CLI::ParseError& error) {
    return app.exit(error) == 0 ? 0 : 2;
  }
  options.align_to_slam_trajectory = !no_align;
  options.completeness_on_observed_surface = completeness_surface == "observed";

  if (write->count() > 0) {
    const absl::Status status = a3d::WriteGroundTruthResults(data_dir, write_truth_dir);
    return status.ok() ? 0 : Fail(status);
  }
  const absl::StatusOr<nlohmann::json> report = a3d::EvaluateResults(data_dir, results_dir, options);
  if (!report.ok()) return Fail(report.status());
  std::cout << report->dump(2) << std::endl;
  return 0;
}

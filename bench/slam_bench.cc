// Model builder speed and accuracy on one scan: frames per second in total and per phase,
// map size, and, when the scan carries a trajectory (a3d-sim ground truth passed with
// --reference, an Open3D trajectory.log, ICL-NUIM's pose.txt), the ATE after alignment and
// the relative pose errors between consecutive frames. Prints one JSON object; with
// --repeats N the build runs N times and fps values are medians.
//
//   build/bench/slam_bench --scan DIR [--reference TUM_FILE] [--repeats 1] [--no-loop-closure]
//                          [--no-global-ba] [--no-pass-association] [--global-ba-iterations N]
//                          [--threads 2] [--out MODEL_DIR]
//                          [--relocalization-min-inliers N] [--no-depth-odometry] [--reinitialize-after N]
//                          [--max-lost-fraction F] [--errors-out CSV]
//   build/bench/slam_bench --scan DIR --reference TUM_FILE --score-trajectory MODEL/trajectory.txt
//                          [--errors-out CSV]
//
// --errors-out writes each pose's position error after the alignment, so a large ATE can be
// traced to where in the scan it arises; --score-trajectory scores a trajectory already built
// (and prints the scale a similarity alignment would take: far from 1 means a depth bias,
// not drift).
//
// A plain harness rather than Google Benchmark: one build is a long stateful run.

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "core/eval/trajectory_metrics.h"
#include "core/scan/scan_reader.h"
#include "core/scan/tum_format.h"
#include "core/slam/model_builder.h"
#include "core/util/logging.h"
#include "bench/bench_stats.h"

namespace {

using json = nlohmann::json;

using ::a3d::bench::Median;

// Errors of the relative motion between consecutive estimated frames against the reference.
json ConsecutiveRelativeErrors(const std::vector<a3d::AssociatedPose>& associated) {
  std::vector<double> translation_m, rotation_deg;
  json pairs = json::array();
  for (size_t i = 1; i < associated.size(); ++i) {
    const a3d::Rigid3d truth = associated[i - 1].world_from_camera_true.Inverse() * associated[i].world_from_camera_true;
    const a3d::Rigid3d estimate =
        associated[i - 1].world_from_camera_estimated.Inverse() * associated[i].world_from_camera_estimated;
    translation_m.push_back(a3d::TranslationDistance(truth, estimate));
    rotation_deg.push_back(a3d::RotationDistanceDeg(truth, estimate));
    if (associated.size() <= 10) {
      pairs.push_back({{"from", associated[i - 1].true_index}, {"to", associated[i].true_index},
                       {"true_translation_m", truth.translation.norm()}, {"translation_error_m", translation_m.back()},
                       {"rotation_error_deg", rotation_deg.back()}});
    }
  }
  json out = {{"pairs", translation_m.size()},
              {"translation_error_m_median", Median(translation_m)},
              {"translation_error_m_max", translation_m.empty() ? 0 : *std::max_element(translation_m.begin(), translation_m.end())},
              {"rotation_error_deg_median", Median(rotation_deg)},
              {"rotation_error_deg_max", rotation_deg.empty() ? 0 : *std::max_element(rotation_deg.begin(), rotation_deg.end())}};
  if (!pairs.empty()) out["each"] = pairs;
  return out;
}

// One line per associated pose: the frame index in the reference, the timestamp and the
// distance between the aligned estimate and the truth, so a large ATE can be traced to the
// stretch of the scan that causes it.
bool WritePositionErrors(const std::vector<a3d::TimedPose>& estimated, const std::vector<a3d::TimedPose>& truth,
                         const a3d::TrajectoryErrors& errors, const std::string& path) {
  std::ofstream file(path);
  file << "true_index,timestamp_ns,position_error_m\n";
  for (const a3d::AssociatedPose& pose : a3d::AssociatePoses(estimated, truth)) {
    const Eigen::Vector3d aligned = errors.truth_from_estimate * pose.world_from_camera_estimated.translation;
    file << pose.true_index << "," << pose.timestamp_ns << ","
         << (aligned - pose.world_from_camera_true.translation).norm() << "\n";
  }
  return static_cast<bool>(file);
}

}  // namespace

int main(int argc, char** argv) {
  a3d::InitLoggingFromEnvironment();
  CLI::App app{"slam_bench: model builder speed and accuracy on one scan"};
  std::string scan_dir, reference, out_dir, errors_out, score_trajectory;
  double max_lost_fraction = -1;
  int repeats = 1, threads = 2, relocalization_min_inliers = -1, reinitialize_after = 0, global_ba_iterations = -1;
  int relocalization_ransac_iterations = -1, relocalization_candidates = -1, min_tracked_inliers = -1;
  double depth_below_coverage = -1, loop_rotation_only_min_deg = -1, klt_min_eigenvalue = -1;
  double pass_association_radius_m = -1;
  bool no_loop_closure = false, no_global_ba = false, no_depth_odometry = false, no_pass_association = false;
  int coast_max_frames = -1;
  app.add_option("--scan", scan_dir, "Scan folder (TUM layout or image folders)")->required();
  app.add_option("--reference", reference, "TUM trajectory to score against (default: the scan's own trajectory)");
  app.add_option("--repeats", repeats, "Builds to run; fps are medians")->check(CLI::Range(1, 20));
  app.add_option("--threads", threads, "Threads for bundle adjustment")->check(CLI::Range(1, 64));
  app.add_flag("--no-loop-closure", no_loop_closure, "Switch loop closure off");
  app.add_flag("--no-global-ba", no_global_ba, "Skip the final global bundle adjustment");
  app.add_flag("--no-pass-association", no_pass_association,
               "Skip matching each keyframe against the other passes' landmarks before the global BA");
  app.add_option("--pass-association-radius-m", pass_association_radius_m,
                 "Camera centres at most this far apart are matched as passes through one place (default: the builder's)");
  app.add_option("--global-ba-iterations", global_ba_iterations, "Iterations of the final global BA (default: the builder's)");
  app.add_flag("--no-depth-odometry", no_depth_odometry, "Do not bridge texture-poor frames with depth ICP");
  app.add_option("--coast-max-frames", coast_max_frames,
                 "Frames in a row that weak flow far from the prediction is replaced by it; 0: never (default: the builder's)");
  app.add_option("--reinitialize-after", reinitialize_after,
                 "Start a new map segment after N lost frames (experimental; 0: never)");
  app.add_option("--out", out_dir, "Write the (last) model here");
  app.add_option("--score-trajectory", score_trajectory,
                 "Score this TUM trajectory (a model's trajectory.txt) instead of building; needs --errors-out");
  app.add_option("--errors-out", errors_out,
                 "Write each pose's position error after the ATE alignment here (CSV), to see where it arises");
  app.add_option("--max-lost-fraction", max_lost_fraction,
                 "Fraction of lost frames that fails the build (default: the builder's)");
  app.add_option("--relocalization-min-inliers", relocalization_min_inliers,
                 "Inliers a relocalization needs (default: the builder's)");
  app.add_option("--relocalization-ransac-iterations", relocalization_ransac_iterations,
                 "PnP RANSAC iterations per relocalization candidate (default: the builder's)");
  app.add_option("--relocalization-candidates", relocalization_candidates,
                 "Old keyframes the retrieval offers a lost frame (default: the builder's)");
  app.add_option("--min-tracked-inliers", min_tracked_inliers,
                 "Followed landmarks a tracked pose needs; fewer is lost or depth-tracked (default: the builder's)");
  app.add_option("--depth-odometry-below-coverage", depth_below_coverage,
                 "Depth odometry replaces a flow pose whose landmarks cover less of the image (default: the builder's)");
  app.add_option("--loop-rotation-only-min-deg", loop_rotation_only_min_deg,
                 "Turn from which a loop too large to be drift corrects the heading only; 0: never (default: the builder's)");
  app.add_option("--klt-min-eigenvalue", klt_min_eigenvalue,
                 "Followed points on patches with a smaller structure-tensor eigenvalue are dropped (default: the builder's)");
  CLI11_PARSE(app, argc, argv);

  absl::StatusOr<a3d::RgbdScan> scan = a3d::ReadScan(scan_dir);
  if (!scan.ok()) {
    std::cerr << "slam_bench: " << scan.status().message() << "\n";
    return 1;
  }
  std::vector<a3d::TimedPose> truth = scan->trajectory;
  std::string truth_source = scan->trajectory_source;
  if (!reference.empty()) {
    absl::StatusOr<std::vector<a3d::TimedPose>> read = a3d::ReadTumTrajectory(reference);
    if (!read.ok()) {
      std::cerr << "slam_bench: " << read.status().message() << "\n";
      return 1;
    }
    truth = *read;
    truth_source = reference;
  }
  if (!score_trajectory.empty()) {
    absl::StatusOr<std::vector<a3d::TimedPose>> estimated = a3d::ReadTumTrajectory(score_trajectory);
    if (!estimated.ok()) {
      std::cerr << "slam_bench: " << estimated.status().message() << "\n";
      return 1;
    }
    absl::StatusOr<a3d::TrajectoryErrors> errors = a3d::ComputeTrajectoryErrors(*estimated, truth, {});
    if (!errors.ok()) {
      std::cerr << "slam_bench: " << errors.status().message() << "\n";
      return 1;
    }
    if (!errors_out.empty() && !WritePositionErrors(*estimated, truth, *errors, errors_out)) {
      std::cerr << "slam_bench: cannot write " << errors_out << "\n";
      return 1;
    }
    // A scale that differs from 1 in the similarity alignment points at a metric bias
    // (depth), not at drift.
    a3d::TrajectoryErrorOptions with_scale;
    with_scale.estimate_scale = true;
    absl::StatusOr<a3d::TrajectoryErrors> scaled = a3d::ComputeTrajectoryErrors(*estimated, truth, with_scale);
    std::cout << json{{"trajectory", score_trajectory},
                      {"reference", truth_source},
                      {"ate_rmse_m", errors->ate_rmse_m},
                      {"ate_max_m", errors->ate_max_m},
                      {"associated_poses", errors->associated_poses},
                      {"similarity_scale", scaled.ok() ? json(scaled->truth_from_estimate.scale) : json(nullptr)},
                      {"ate_rmse_m_with_scale", scaled.ok() ? json(scaled->ate_rmse_m) : json(nullptr)}}
                     .dump(2)
              << std::endl;
    return 0;
  }
  a3d::slam::ModelBuilderOptions options;
  options.loop_closure = !no_loop_closure;
  options.global_bundle_adjustment = !no_global_ba;
  options.associate_across_passes = !no_pass_association;
  if (global_ba_iterations > 0) options.global_ba_iterations = global_ba_iterations;
  if (pass_association_radius_m > 0) options.pass_association_radius_m = pass_association_radius_m;
  options.threads = threads;
  options.depth_odometry = !no_depth_odometry;
  if (coast_max_frames >= 0) options.coast_max_frames = coast_max_frames;
  if (klt_min_eigenvalue >= 0) options.klt_min_eigenvalue = klt_min_eigenvalue;
  if (loop_rotation_only_min_deg >= 0) options.loop_rotation_only_min_deg = loop_rotation_only_min_deg;
  options.reinitialize_after_lost_frames = reinitialize_after;
  if (max_lost_fraction >= 0) options.max_lost_fraction = max_lost_fraction;
  if (relocalization_min_inliers > 0) options.relocalization_min_inliers = relocalization_min_inliers;
  if (relocalization_ransac_iterations > 0) options.relocalization_ransac_iterations = relocalization_ransac_iterations;
  if (relocalization_candidates > 0) options.relocalization_candidates = relocalization_candidates;
  if (min_tracked_inliers > 0) options.min_tracked_inliers = min_tracked_inliers;
  if (depth_below_coverage >= 0) options.depth_odometry_below_coverage = depth_below_coverage;

  std::vector<double> fps;
  std::map<std::string, std::vector<double>> phase_ms_per_frame;
  std::optional<a3d::slam::Model> model;
  for (int r = 0; r < repeats; ++r) {
    absl::StatusOr<a3d::slam::Model> built = a3d::slam::BuildModel(*scan, options);
    if (!built.ok()) {
      std::cerr << "slam_bench: " << built.status().message() << "\n";
      return 1;
    }
    const json& report = built->report;
    fps.push_back(report["frames_per_second"].get<double>());
    const double frames = report["frames"].get<double>();
    for (const auto& [phase, seconds] : report["timings_s"].items()) {
      phase_ms_per_frame[phase].push_back(1000.0 * seconds.get<double>() / frames);
    }
    model = *std::move(built);
  }
  json phases = json::object();
  for (const auto& [phase, values] : phase_ms_per_frame) phases[phase] = Median(values);
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  json out = {{"scan", scan_dir},
              {"frames", model->report["frames"]},
              {"resolution", std::to_string(scan->camera.width) + "x" + std::to_string(scan->camera.height)},
              {"repeats", repeats},
              {"fps_median", Median(fps)},
              {"fps_all", fps},
              {"ms_per_frame_by_phase", phases},
              {"peak_rss_mib", usage.ru_maxrss / 1024.0},
              {"loop_closure", options.loop_closure},
              {"report", model->report}};
  if (!truth.empty()) {
    absl::StatusOr<a3d::TrajectoryErrors> errors = a3d::ComputeTrajectoryErrors(model->trajectory, truth, {});
    if (errors.ok()) {
      out["reference"] = truth_source;
      out["ate_rmse_m"] = errors->ate_rmse_m;
      out["ate_max_m"] = errors->ate_max_m;
      out["associated_poses"] = errors->associated_poses;
      out["rpe_trans_m_per_m"] = errors->rpe_trans_m_per_m ? json(*errors->rpe_trans_m_per_m) : json(nullptr);
      out["consecutive"] = ConsecutiveRelativeErrors(a3d::AssociatePoses(model->trajectory, truth));
      if (!errors_out.empty() && !WritePositionErrors(model->trajectory, truth, *errors, errors_out)) {
        std::cerr << "slam_bench: cannot write " << errors_out << "\n";
        return 1;
      }
    } else {
      out["reference_error"] = std::string(errors.status().message());
    }
  }
  if (!out_dir.empty()) {
    absl::Status written = a3d::slam::WriteModel(*model, out_dir);
    if (!written.ok()) {
      std::cerr << "slam_bench: " << written.message() << "\n";
      return 1;
    }
  }
  std::cout << out.dump(2) << std::endl;
  return 0;
}

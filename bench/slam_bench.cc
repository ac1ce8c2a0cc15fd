// Model builder speed and accuracy on one scan: frames per second in total and per phase,
// map size, and, when the scan carries a trajectory (a3d-sim ground truth passed with
// --reference, an Open3D trajectory.log, ICL-NUIM's pose.txt), the ATE after alignment and
// the relative pose errors between consecutive frames. Prints one JSON object; with
// --repeats N the build runs N times and fps values are medians.
//
//   build/bench/slam_bench --scan DIR [--reference TUM_FILE] [--repeats 1] [--no-loop-closure]
//                          [--no-global-ba] [--threads 2] [--out MODEL_DIR]
//                          [--relocalization-min-inliers N] [--depth-odometry] [--reinitialize-after N]
//
// A plain harness rather than Google Benchmark: one build is a long stateful run.

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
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

namespace {

using json = nlohmann::json;

double Median(std::vector<double> values) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  const size_t n = values.size();
  return n % 2 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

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

}  // namespace

int main(int argc, char** argv) {
  a3d::InitLoggingFromEnvironment();
  CLI::App app{"slam_bench: model builder speed and accuracy on one scan"};
  std::string scan_dir, reference, out_dir;
  int repeats = 1, threads = 2, relocalization_min_inliers = -1, reinitialize_after = 0;
  bool no_loop_closure = false, no_global_ba = false, depth_odometry = false;
  app.add_option("--scan", scan_dir, "Scan folder (TUM layout or image folders)")->required();
  app.add_option("--reference", reference, "TUM trajectory to score against (default: the scan's own trajectory)");
  app.add_option("--repeats", repeats, "Builds to run; fps are medians")->check(CLI::Range(1, 20));
  app.add_option("--threads", threads, "Threads for bundle adjustment")->check(CLI::Range(1, 64));
  app.add_flag("--no-loop-closure", no_loop_closure, "Switch loop closure off");
  app.add_flag("--no-global-ba", no_global_ba, "Skip the final global bundle adjustment");
  app.add_flag("--depth-odometry", depth_odometry, "Bridge texture-poor frames with depth ICP (experimental)");
  app.add_option("--reinitialize-after", reinitialize_after,
                 "Start a new map segment after N lost frames (experimental; 0: never)");
  app.add_option("--out", out_dir, "Write the (last) model here");
  app.add_option("--relocalization-min-inliers", relocalization_min_inliers,
                 "Inliers a relocalization needs (default: the builder's)");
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
  a3d::slam::ModelBuilderOptions options;
  options.loop_closure = !no_loop_closure;
  options.global_bundle_adjustment = !no_global_ba;
  options.threads = threads;
  options.depth_odometry = depth_odometry;
  options.reinitialize_after_lost_frames = reinitialize_after;
  if (relocalization_min_inliers > 0) options.relocalization_min_inliers = relocalization_min_inliers;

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

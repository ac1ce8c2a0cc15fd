// Why a full search fails (issue 7): for chosen frames of a simulated ETG recording, the
// search is repeated with the true pose at hand, so retrieval failures and matching failures
// can be told apart. Per frame it reports
//   - the retrieval candidates (vocabulary tree) and how far the nearest of them is from the
//     true pose, and the rank of the best "oracle" keyframe (near the true pose, looking the
//     same way) in the retrieval's ranking;
//   - for the retrieved candidates, for the oracle keyframes, and for every landmark the true
//     pose sees: ratio-test matches, how many of them the true pose explains (reprojection
//     within --true-px), and PnP RANSAC inliers.
// One CSV row per frame (--out) and a JSON summary on stdout.
//
//   build/bench/localization_diagnose --model MODEL --recording DATA/recordings/P01
//       --truth DATA/groundtruth/recordings/P01/camera_trajectory.txt
//       --scan-truth DATA/groundtruth/scan_trajectory.txt
//       [--frames-csv FRAMES.csv --status lost] [--every N] --out diag.csv
//
// The model's frame is aligned to the truth's by its keyframe trajectory against
// --scan-truth (Horn, rigid), as a3d-eval aligns the SLAM trajectory.

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>
#include <unordered_set>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "core/capture/recording_io.h"
#include "core/eval/alignment.h"
#include "core/features/features.h"
#include "core/localization/localizer.h"
#include "core/scan/tum_format.h"
#include "core/slam/model.h"
#include "core/slam/pnp.h"

namespace {

using a3d::Rigid3d;

int Fail(const std::string& message) {
  std::cerr << "localization_diagnose: " << message << "\n";
  return 1;
}

struct MatchCounts {
  int train_landmarks = 0;
  int matches = 0;
  int true_matches = 0;  // explained by the true pose
  int pnp_inliers = 0;
  double pnp_error_m = -1;  // of the PnP pose against the truth; -1 when PnP failed
};

struct Diagnoser {
  const a3d::slam::Model* model = nullptr;
  a3d::Camera camera;
  double true_px = 4;
  double match_ratio = 0.8;

  std::optional<Eigen::Vector2d> Normalize(const Eigen::Vector2d& pixel) const {
    const std::optional<Eigen::Vector3d> ray = camera.PixelToRay(pixel);
    if (!ray || ray->z() < 0.05) return std::nullopt;
    return Eigen::Vector2d(ray->head<2>() / ray->z());
  }

  // Matches the frame's features to `landmarks` (each once) and scores them with the truth.
  MatchCounts Match(const a3d::features::FrameFeatures& features, const std::vector<int>& landmarks,
                    const Rigid3d& true_world_from_camera) const {
    MatchCounts counts;
    counts.train_landmarks = static_cast<int>(landmarks.size());
    if (landmarks.empty() || features.keypoints.empty()) return counts;
    a3d::features::Descriptors train(static_cast<Eigen::Index>(landmarks.size()), 128);
    for (size_t i = 0; i < landmarks.size(); ++i) {
      const auto& d = model->landmarks[landmarks[i]].descriptor;
      std::copy(d.begin(), d.end(), &train(static_cast<Eigen::Index>(i), 0));
    }
    const Rigid3d camera_from_world = true_world_from_camera.Inverse();
    std::vector<Eigen::Vector3d> points_world;
    std::vector<a3d::slam::PointObservation> observations;
    for (const a3d::features::DescriptorMatch& match : a3d::features::MatchDescriptors(features.descriptors, train, match_ratio)) {
      const Eigen::Vector2d pixel = features.keypoints[match.query].pixel.cast<double>();
      const std::optional<Eigen::Vector2d> normalized = Normalize(pixel);
      if (!normalized) continue;
      const Eigen::Vector3d& point_world = model->landmarks[landmarks[match.train]].position_world;
      ++counts.matches;
      const std::optional<Eigen::Vector2d> projected = camera.Project(camera_from_world * point_world);
      if (projected && (*projected - pixel).norm() <= true_px) ++counts.true_matches;
      a3d::slam::PointObservation observation;
      observation.normalized = *normalized;
      points_world.push_back(point_world);
      observations.push_back(observation);
    }
    const std::optional<a3d::slam::PnpEstimate> estimate =
        a3d::slam::PnpRansac(points_world, observations, camera.fx, 4, 4, 300);
    if (estimate) {
      counts.pnp_inliers = static_cast<int>(std::count(estimate->inlier.begin(), estimate->inlier.end(), true));
      counts.pnp_error_m = (estimate->world_from_camera.translation - true_world_from_camera.translation).norm();
    }
    return counts;
  }

  std::vector<int> LandmarksOfKeyframes(const std::vector<int>& keyframes) const {
    std::vector<int> landmarks;
    std::unordered_set<int> seen;
    for (int id : keyframes) {
      for (int landmark : model->keyframes[id].landmark_of_keypoint) {
        if (landmark >= 0 && seen.insert(landmark).second) landmarks.push_back(landmark);
      }
    }
    return landmarks;
  }

  // Every landmark in front of the true pose that projects into the image within `range_m`.
  std::vector<int> VisibleLandmarks(const Rigid3d& true_world_from_camera, double range_m) const {
    const Rigid3d camera_from_world = true_world_from_camera.Inverse();
    std::vector<int> visible;
    for (const a3d::slam::Landmark& landmark : model->landmarks) {
      const Eigen::Vector3d p = camera_from_world * landmark.position_world;
      if (p.z() < 0.2 || p.norm() > range_m) continue;
      const std::optional<Eigen::Vector2d> pixel = camera.Project(p);
      if (pixel && camera.IsInImage(*pixel)) visible.push_back(landmark.id);
    }
    return visible;
  }
};

double AngleDeg(const Rigid3d& a, const Rigid3d& b) {
  const Eigen::Vector3d za = a.rotation * Eigen::Vector3d::UnitZ(), zb = b.rotation * Eigen::Vector3d::UnitZ();
  return std::acos(std::clamp(za.dot(zb), -1.0, 1.0)) * 180 / M_PI;
}

// Frames (timestamps) whose status in a localization_bench --frames-out CSV is `status`.
absl::StatusOr<std::set<int64_t>> FramesWithStatus(const std::string& path, const std::string& status) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError("cannot read " + path);
  std::set<int64_t> frames;
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    std::stringstream row(line);
    std::string timestamp, frame_status;
    std::getline(row, timestamp, ',');
    std::getline(row, frame_status, ',');
    if (frame_status == status) frames.insert(std::stoll(timestamp));
  }
  return frames;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"localization_diagnose: why full searches fail, with the true pose at hand"};
  std::string model_dir, recording_dir, truth_path, scan_truth_path, frames_csv, status = "lost", out_path;
  int every = 0, oracle_keyframes = 5, candidates = 5;
  double oracle_radius_m = 1.5, oracle_angle_deg = 40, visible_range_m = 6;
  Diagnoser d;
  const a3d::localization::LocalizerOptions search;  // the localizer's defaults: the features its search sees
  app.add_option("--model", model_dir, "Model folder")->required();
  app.add_option("--recording", recording_dir, "Neutral recording folder")->required();
  app.add_option("--truth", truth_path, "True scene-camera trajectory of the recording (TUM)")->required();
  app.add_option("--scan-truth", scan_truth_path, "True scan trajectory, to align the model's frame")->required();
  app.add_option("--frames-csv", frames_csv, "localization_bench --frames-out CSV: diagnose the frames with --status");
  app.add_option("--status", status, "Status of the frames to diagnose (lost, tracked, relocalized)");
  app.add_option("--every", every, "Diagnose every N-th frame instead (with or without --frames-csv)");
  app.add_option("--candidates", candidates, "Retrieval candidates, as the localizer's retrieval_candidates");
  app.add_option("--oracle-keyframes", oracle_keyframes, "Keyframes nearest the true pose to match against");
  app.add_option("--oracle-radius-m", oracle_radius_m, "Oracle keyframes lie within this distance ...");
  app.add_option("--oracle-angle-deg", oracle_angle_deg, "... and look within this angle of the true view");
  app.add_option("--true-px", d.true_px, "A match is true when the true pose reprojects it within this");
  app.add_option("--match-ratio", d.match_ratio, "Descriptor ratio test");
  app.add_option("--out", out_path, "Per-frame CSV")->required();
  CLI11_PARSE(app, argc, argv);

  absl::StatusOr<a3d::slam::Model> model = a3d::slam::ReadModel(model_dir);
  if (!model.ok()) return Fail(std::string(model.status().message()));
  absl::StatusOr<a3d::Recording> recording = a3d::ReadNeutralRecording(recording_dir);
  if (!recording.ok()) return Fail(std::string(recording.status().message()));
  if (!recording->scene_camera) return Fail("the recording has no scene camera calibration");
  absl::StatusOr<std::vector<a3d::TimedPose>> truth = a3d::ReadTumTrajectory(truth_path);
  if (!truth.ok()) return Fail(std::string(truth.status().message()));
  absl::StatusOr<std::vector<a3d::TimedPose>> scan_truth = a3d::ReadTumTrajectory(scan_truth_path);
  if (!scan_truth.ok()) return Fail(std::string(scan_truth.status().message()));
  d.model = &*model;
  d.camera = *recording->scene_camera;

  // model_from_truth from the keyframe trajectory's timestamps that the scan truth has.
  std::map<int64_t, Eigen::Vector3d> truth_at;
  for (const a3d::TimedPose& pose : *scan_truth) truth_at[pose.timestamp_ns / 1000000] = pose.world_from_camera.translation;
  std::vector<Eigen::Vector3d> p_truth, p_model;
  for (const a3d::TimedPose& pose : model->trajectory) {
    auto it = truth_at.find(pose.timestamp_ns / 1000000);
    if (it == truth_at.end()) continue;
    p_truth.push_back(it->second);
    p_model.push_back(pose.world_from_camera.translation);
  }
  absl::StatusOr<a3d::SimilarityTransform> model_from_truth = a3d::AlignPointSets(p_truth, p_model, false);
  if (!model_from_truth.ok()) return Fail("aligning the model to the scan truth: " + std::string(model_from_truth.status().message()));
  std::map<int64_t, Rigid3d> true_pose_at;
  for (const a3d::TimedPose& pose : *truth) true_pose_at[pose.timestamp_ns / 1000000] = model_from_truth->TransformPose(pose.world_from_camera);

  std::set<int64_t> chosen;
  if (!frames_csv.empty()) {
    absl::StatusOr<std::set<int64_t>> frames = FramesWithStatus(frames_csv, status);
    if (!frames.ok()) return Fail(std::string(frames.status().message()));
    chosen = *frames;
  }
  const std::vector<int64_t>& timestamps = recording->scene_video.frame_timestamps_ns;
  cv::VideoCapture video(recording->scene_video.video_path.string());
  if (!video.isOpened()) return Fail("cannot open " + recording->scene_video.video_path.string());

  std::ofstream out(out_path);
  out << "timestamp_ns,keypoints,nearest_candidate_m,nearest_candidate_deg,oracle_keyframes,oracle_rank,"
         "cand_landmarks,cand_matches,cand_true,cand_pnp,cand_pnp_error_m,"
         "oracle_landmarks,oracle_matches,oracle_true,oracle_pnp,oracle_pnp_error_m,"
         "visible_landmarks,visible_matches,visible_true,visible_pnp\n";
  int diagnosed = 0, retrieval_missed = 0, oracle_would_pass = 0, visible_would_pass = 0;
  cv::Mat bgr, gray;
  for (size_t i = 0; i < timestamps.size(); ++i) {
    if (!video.read(bgr)) break;
    const bool pick = every > 0 ? (i % every == 0 && (chosen.empty() || chosen.count(timestamps[i]))) : chosen.count(timestamps[i]) > 0;
    if (!pick) continue;
    auto true_it = true_pose_at.find(timestamps[i] / 1000000);
    if (true_it == true_pose_at.end()) continue;
    const Rigid3d& true_pose = true_it->second;
    cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
    const a3d::features::GrayImage image{gray.cols, gray.rows, std::vector<uint8_t>(gray.datastart, gray.dataend)};
    absl::StatusOr<a3d::features::FrameFeatures> features =
        a3d::localization::ExtractSearchFeatures(image, search.search_width_px, search.sift);
    if (!features.ok()) return Fail(std::string(features.status().message()));

    const a3d::features::BowVector bow = model->vocabulary.Transform(features->descriptors);
    const std::vector<a3d::features::ImageQueryResult> ranking = model->database.Query(bow, static_cast<int>(model->keyframes.size()));
    std::vector<int> retrieved;
    double nearest_m = 1e9, nearest_deg = 0;
    for (size_t r = 0; r < ranking.size() && static_cast<int>(r) < candidates; ++r) {
      retrieved.push_back(ranking[r].image_id);
      const Rigid3d& keyframe = model->keyframes[ranking[r].image_id].world_from_camera;
      const double m = (keyframe.translation - true_pose.translation).norm();
      if (m < nearest_m) nearest_m = m, nearest_deg = AngleDeg(keyframe, true_pose);
    }
    std::vector<std::pair<double, int>> near;
    for (const a3d::slam::Keyframe& keyframe : model->keyframes) {
      const double m = (keyframe.world_from_camera.translation - true_pose.translation).norm();
      if (m <= oracle_radius_m && AngleDeg(keyframe.world_from_camera, true_pose) <= oracle_angle_deg) near.emplace_back(m, keyframe.id);
    }
    std::sort(near.begin(), near.end());
    std::vector<int> oracle;
    for (size_t k = 0; k < near.size() && static_cast<int>(k) < oracle_keyframes; ++k) oracle.push_back(near[k].second);
    int oracle_rank = -1;
    for (size_t r = 0; r < ranking.size() && oracle_rank < 0; ++r) {
      if (std::find(oracle.begin(), oracle.end(), ranking[r].image_id) != oracle.end()) oracle_rank = static_cast<int>(r);
    }
    const MatchCounts c = d.Match(*features, d.LandmarksOfKeyframes(retrieved), true_pose);
    const MatchCounts o = d.Match(*features, d.LandmarksOfKeyframes(oracle), true_pose);
    const MatchCounts v = d.Match(*features, d.VisibleLandmarks(true_pose, visible_range_m), true_pose);
    out << timestamps[i] << "," << features->keypoints.size() << "," << nearest_m << "," << nearest_deg << "," << oracle.size()
        << "," << oracle_rank << "," << c.train_landmarks << "," << c.matches << "," << c.true_matches << "," << c.pnp_inliers
        << "," << c.pnp_error_m << "," << o.train_landmarks << "," << o.matches << "," << o.true_matches << "," << o.pnp_inliers
        << "," << o.pnp_error_m << "," << v.train_landmarks << "," << v.matches << "," << v.true_matches << "," << v.pnp_inliers
        << "\n";
    ++diagnosed;
    if (oracle_rank < 0 || oracle_rank >= candidates) ++retrieval_missed;
    if (o.true_matches >= 25) ++oracle_would_pass;
    if (v.true_matches >= 25) ++visible_would_pass;
    if (diagnosed % 25 == 0) std::cerr << diagnosed << " frames diagnosed\n";
  }
  const nlohmann::json summary = {{"frames", diagnosed},
                                  {"retrieval_missed_oracle", retrieval_missed},
                                  {"oracle_true_matches_ge_25", oracle_would_pass},
                                  {"visible_true_matches_ge_25", visible_would_pass}};
  std::cout << summary.dump(2) << std::endl;
  return 0;
}

// The localizer on one ETG recording against a built model (issue 7): frames per second,
// ms per frame, and how many frames were tracked, relocalized and lost. Prints one JSON
// object. With --trajectory-out the localized poses are written as TUM, which a3d-eval
// scores as OUT/localization/<participant>/camera_trajectory.txt (with the model's scan
// trajectory as OUT/slam/trajectory.txt for the alignment).
//
//   build/bench/localization_bench --model MODEL_DIR --recording RECORDING_DIR
//                                  [--no-tracking] [--no-guided-search] [--max-frames N] [--trajectory-out FILE]
//                                  [--frames-out FILE.csv]
//
// Decoding is timed apart from localization (the video is decoded in the same thread here).

#include <algorithm>
#include <chrono>
#include <iostream>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "core/capture/recording_io.h"
#include "core/localization/sequence_localizer.h"
#include "core/scan/tum_format.h"
#include "core/slam/model.h"
#include "core/util/file_io.h"

namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

int Fail(const std::string& message) {
  std::cerr << "localization_bench: " << message << "\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"localization_bench: the localizer on one ETG recording against a built model"};
  std::string model_dir, recording_dir, trajectory_out, frames_out;
  bool no_tracking = false;
  int max_frames = 0;
  app.add_option("--model", model_dir, "Model folder (build-model's model/)")->required();
  app.add_option("--recording", recording_dir, "Neutral recording folder (a3d-sim's recordings/<participant>)")->required();
  app.add_flag("--no-tracking", no_tracking, "A full search (SIFT + retrieval + PnP) on every frame: the paper's method");
  app.add_option("--max-frames", max_frames, "Stop after this many frames (0: all)");
  app.add_option("--trajectory-out", trajectory_out, "Write the localized poses here (TUM)");
  a3d::localization::SequenceLocalizerOptions sequence_options;
  a3d::localization::LocalizerOptions& options = sequence_options.localizer;
  bool no_backward_fill = false, no_drift_correction = false;
  app.add_flag("--no-drift-correction", no_drift_correction, "Do not take the drift found by a search out of the frames before it");
  app.add_flag("--no-backward-fill", no_backward_fill, "Do not fill lost stretches backwards from where the place was found again");
  app.add_option("--retrieval-candidates", options.retrieval_candidates, "Keyframes a full search matches against");
  app.add_option("--min-inliers", options.min_inliers, "PnP inliers a full search needs");
  app.add_option("--min-inlier-share", options.min_inlier_share, "Share of its matches a full search needs as inliers");
  app.add_option("--tracking-min-inliers", options.tracking_min_inliers, "Inliers below which tracking searches afresh");
  app.add_option("--max-frames-per-anchor", options.max_frames_per_anchor, "A full search at least every N frames");
  app.add_option("--unverified-search-interval", options.unverified_search_interval_frames,
                 "While the flow runs on projected or chained landmarks, a full search every N frames");
  app.add_option("--max-jump-m", options.max_jump_m, "Jump gate: metres a full search may move the camera at once");
  app.add_option("--max-features", options.sift.max_features, "SIFT keypoints per searched frame");
  app.add_option("--match-ratio", options.match_ratio, "Descriptor ratio test");
  app.add_option("--lost-search-interval", options.lost_search_interval_frames, "While lost, a full search every N frames");
  app.add_option("--max-search-turn-deg-s", options.max_search_turn_deg_s, "A due search waits while the camera turns faster");
  app.add_option("--search-width-px", options.search_width_px, "A full search shrinks the frame to about this width");
  app.add_option("--tracking-min-inlier-share", options.tracking_min_inlier_share, "Tracked pose refused below this inlier share");
  bool no_backoff = false;
  app.add_flag("--no-search-backoff", no_backoff, "Search every unverified interval however many searches failed");
  bool no_guided = false;
  app.add_flag("--no-guided-search", no_guided, "A search that retrieval fails does not match around the tracked pose");
  bool retrieval_first = false;
  app.add_flag("--retrieval-first", retrieval_first, "Retrieval before matching around the tracked pose (default: after)");
  app.add_option("--guided-search-width-px", options.guided_search_width_px, "A guided search's SIFT at about this width (0: --search-width-px)");
  app.add_option("--guided-radius-px", options.guided_radius_px, "Guided search: window around a landmark's projection");
  bool no_bridge = false;
  app.add_flag("--no-bridge", no_bridge, "No bridge on triangulated corners through places the scan did not see");
  app.add_option("--bridge-max-s", options.bridge_max_s, "Longest bridge since the model's landmarks last localized");
  app.add_option("--bridge-min-parallax-deg", options.mapless.min_parallax_deg, "A corner is triangulated from rays this far apart");
  app.add_option("--bridge-max-reprojection-px", options.mapless.max_reprojection_px, "A corner the pose misses by more is dropped");
  app.add_option("--bridge-max-flow-error", options.mapless.max_flow_error, "A corner's flow with a larger patch difference is dropped");
  app.add_option("--max-search-wait-frames", options.max_search_wait_frames, "A due search waits for a turn at most this many frames");
  app.add_option("--frames-out", frames_out, "Write one CSV row per frame: timestamp_ns,status,inliers,matches,ms,bridged");
  CLI11_PARSE(app, argc, argv);

  absl::StatusOr<a3d::slam::Model> model = a3d::slam::ReadModel(model_dir);
  if (!model.ok()) return Fail(std::string(model.status().message()));
  absl::StatusOr<a3d::Recording> recording = a3d::ReadNeutralRecording(recording_dir);
  if (!recording.ok()) return Fail(std::string(recording.status().message()));
  if (!recording->scene_camera) return Fail("the recording has no scene camera calibration");
  if (recording->scene_video.video_path.empty()) return Fail("the recording has no scene video");
  options.tracking = !no_tracking;
  options.bridge_uncharted = !no_bridge;
  options.guided_search = !no_guided;
  options.search_backoff = !no_backoff;
  if (retrieval_first) options.guided_search_first = false;
  sequence_options.fill_backwards = !no_backward_fill;
  sequence_options.correct_drift = !no_drift_correction;
  absl::StatusOr<std::unique_ptr<a3d::localization::SequenceLocalizer>> localizer =
      a3d::localization::SequenceLocalizer::Create(&*model, *recording->scene_camera, sequence_options);
  if (!localizer.ok()) return Fail(std::string(localizer.status().message()));

  cv::VideoCapture video(recording->scene_video.video_path.string());
  if (!video.isOpened()) return Fail("cannot open " + recording->scene_video.video_path.string());
  const std::vector<int64_t>& timestamps = recording->scene_video.frame_timestamps_ns;
  double decode_s = 0, localize_s = 0;
  std::vector<double> frame_ms;
  cv::Mat bgr, gray;
  int frames = 0;
  for (size_t i = 0; i < timestamps.size() && (max_frames <= 0 || frames < max_frames); ++i) {
    const Clock::time_point t0 = Clock::now();
    if (!video.read(bgr)) break;
    cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
    a3d::features::GrayImage image{gray.cols, gray.rows, std::vector<uint8_t>(gray.datastart, gray.dataend)};
    const Clock::time_point t1 = Clock::now();
    const absl::Status added = (*localizer)->Add(image, timestamps[i]);
    const Clock::time_point t2 = Clock::now();
    if (!added.ok()) return Fail(std::string(added.message()));
    decode_s += Seconds(t0, t1);
    localize_s += Seconds(t1, t2);
    frame_ms.push_back(1000 * Seconds(t1, t2));
    ++frames;
  }
  std::vector<a3d::TimedPose> poses;
  int counts[3] = {0, 0, 0};
  std::string frames_csv = "timestamp_ns,status,inliers,matches,ms,bridged\n";
  int bridged = 0;
  const std::vector<a3d::localization::FrameLocalization>& results = (*localizer)->results();
  for (size_t i = 0; i < results.size(); ++i) {
    const a3d::localization::FrameLocalization& result = results[i];
    ++counts[static_cast<int>(result.status)];
    frames_csv += std::to_string(result.timestamp_ns) + "," + std::string(a3d::localization::FrameStatusName(result.status)) +
                  "," + std::to_string(result.inliers) + "," + std::to_string(result.matches) + "," +
                  std::to_string(frame_ms[i]) + "," + (result.bridged ? "1" : "0") + "\n";
    if (result.bridged) ++bridged;
    if (result.status != a3d::localization::FrameStatus::kLost) poses.push_back({result.timestamp_ns, result.world_from_camera});
  }
  if (!trajectory_out.empty()) {
    const absl::Status written = a3d::WriteFileAtomically(trajectory_out, a3d::FormatTumTrajectory(poses));
    if (!written.ok()) return Fail(std::string(written.message()));
  }
  if (!frames_out.empty()) {
    const absl::Status written = a3d::WriteFileAtomically(frames_out, frames_csv);
    if (!written.ok()) return Fail(std::string(written.message()));
  }
  std::sort(frame_ms.begin(), frame_ms.end());
  const nlohmann::json out = {
      {"recording", recording_dir},
      {"model", model_dir},
      {"tracking", options.tracking},
      {"frames", frames},
      {"tracked", counts[0]},
      {"relocalized", counts[1]},
      {"lost", counts[2]},
      {"bridged", bridged},
      {"backward_filled", (*localizer)->backward_filled()},
      {"drift_corrected", (*localizer)->drift_corrected()},
      {"localization_rate", frames > 0 ? static_cast<double>(counts[0] + counts[1]) / frames : 0.0},
      {"localize_fps", localize_s > 0 ? frames / localize_s : 0.0},
      {"ms_per_frame_median", frame_ms.empty() ? 0.0 : frame_ms[frame_ms.size() / 2]},
      {"ms_per_frame_p90", frame_ms.empty() ? 0.0 : frame_ms[frame_ms.size() * 9 / 10]},
      {"decode_ms_per_frame", frames > 0 ? 1000 * decode_s / frames : 0.0},
      {"resolution", {recording->scene_camera->width, recording->scene_camera->height}}};
  std::cout << out.dump(2) << std::endl;
  return 0;
}

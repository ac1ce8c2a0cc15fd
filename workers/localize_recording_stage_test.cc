// Stage localize-recording on the builder's revisit aisle (core/slam/revisit_scan_testing.h)
// walked once: the model is built from the scan, and a "recording" is made of its first 90
// colour frames (the scan camera as the scene camera), so every frame should localize where
// the builder put it. A recording of another place (noise frames) completes with rate 0, an
// empty trajectory and the warning; a video of the wrong size is bad input naming the file.
// The model is built once, in the one TEST that needs it (ctest runs each TEST in its own
// process).

#include "workers/localize_recording_stage.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <iostream>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "core/capture/recording_io.h"
#include "core/scan/scan_reader.h"
#include "core/scan/tum_format.h"
#include "core/sim/generator.h"
#include "core/sim/imu_model.h"
#include "core/sim/trajectories.h"
#include "core/slam/model_builder.h"
#include "core/slam/revisit_scan_testing.h"
#include "tests/support/test_support.h"
#include "workers/workers_testing.h"

namespace a3d::workers {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

constexpr int kRecordingFrames = 90;

// A neutral recording in `dir` whose scene video is `frames` (BGR, all one size) at the
// given times, seen through `camera`; gaze at the image centre with every frame.
void WriteRecording(const fs::path& dir, const std::vector<cv::Mat>& frames, const std::vector<int64_t>& timestamps_ns,
                    const Camera& camera, std::vector<ExtraStream> streams = {}) {
  const fs::path clip = dir.parent_path() / (dir.filename().string() + "_clip.avi");
  cv::VideoWriter writer(clip.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 15.0, frames.front().size());
  ASSERT_TRUE(writer.isOpened()) << clip;
  writer.set(cv::VIDEOWRITER_PROP_QUALITY, 95);
  for (const cv::Mat& frame : frames) writer.write(frame);
  writer.release();
  Recording recording;
  recording.source_format = "test";
  recording.scene_camera = camera;
  recording.scene_video.width = camera.width;
  recording.scene_video.height = camera.height;
  recording.scene_video.video_path = clip;
  recording.scene_video.frame_timestamps_ns = timestamps_ns;
  recording.streams = std::move(streams);
  for (const int64_t t : timestamps_ns) {
    GazeSample sample;
    sample.timestamp_ns = t;
    sample.valid = true;
    sample.gaze_px = {camera.cx, camera.cy};
    recording.gaze.push_back(sample);
  }
  const absl::Status written = WriteNeutralRecording(recording, dir);
  ASSERT_TRUE(written.ok()) << written;
  fs::remove(clip);
}

StageContext ContextFor(const fs::path& recording, const fs::path& out, nlohmann::json parameters) {
  fs::create_directories(out);
  if (parameters.is_null()) parameters = nlohmann::json::object();  // `{}` at the call sites
  return StageContext{recording, out, std::move(parameters), "recording", {}, {}};
}

double Median(std::vector<double> values) {
  if (values.empty()) return 1e9;
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

void ExpectBlankStretchFilledFromImu(const fs::path& dir, const RgbdScan& scan,
                                     const std::map<int64_t, Eigen::Vector3d>& built) {
  constexpr int kBlankFrames = 20;
  const absl::StatusOr<std::vector<TimedPose>> truth = ReadTumTrajectory(dir / "sim" / "groundtruth" / "scan_trajectory.txt");
  ASSERT_TRUE(truth.ok()) << truth.status();
  std::vector<cv::Mat> frames;
  std::vector<int64_t> timestamps;
  const int count = static_cast<int>(scan.frames.size());
  const int blank_first = count / 2 - kBlankFrames / 2;
  for (int i = 0; i < count; ++i) {
    cv::Mat frame = cv::imread((scan.root / scan.frames[i].rgb_path).string(), cv::IMREAD_COLOR);
    if (i >= blank_first && i < blank_first + kBlankFrames) frame.setTo(cv::Scalar(128, 128, 128));
    frames.push_back(frame);
    timestamps.push_back(scan.frames[i].timestamp_ns);
  }
  sim::ImuOptions imu;
  imu.seed = 11;
  WriteRecording(dir / "blank", frames, timestamps, scan.camera,
                 {sim::SimulateImu(imu, sim::PoseTrack(*truth), timestamps.front() - 100'000'000, timestamps.back())});
  const absl::StatusOr<StageResult> vision_only = RunStage(
      "localize-recording", ContextFor(dir / "blank", dir / "out_blank_vision", {{"model", "../build"}, {"imu", false}}));
  ASSERT_TRUE(vision_only.ok()) << vision_only.status();
  EXPECT_GE(vision_only->summary["lost"].get<int>(), kBlankFrames) << "a blank frame cannot be localized";
  EXPECT_EQ(vision_only->summary["imu"]["reason"], "turned off (parameter imu=false)");

  const absl::StatusOr<StageResult> result =
      RunStage("localize-recording", ContextFor(dir / "blank", dir / "out_blank", {{"model", "../build"}}));
  ASSERT_TRUE(result.ok()) << result.status();
  const nlohmann::json& report = result->summary;
  std::cout << "imu: " << report["imu"].dump() << "\n";
  ASSERT_EQ(report["imu"]["used"], true) << report["imu"].dump();
  EXPECT_EQ(report["lost"].get<int>() + report["imu"]["filled_frames"].get<int>(),
            vision_only->summary["lost"].get<int>());
  // The IMU's poses: the lost frames filled, the vision frames a fill replaced, and the
  // drifted tracked frames between searches.
  EXPECT_EQ(report["inertial"].get<int>(), report["imu"]["filled_frames"].get<int>() +
                                               report["imu"]["replaced_frames"].get<int>() +
                                               report["imu"]["drift"]["replaced_frames"].get<int>());
  EXPECT_GE(report["inertial"].get<int>(), kBlankFrames);
  EXPECT_LT(report["imu"]["calibration"]["gravity_m_s2"].get<double>(), 10.3);
  EXPECT_GT(report["imu"]["calibration"]["gravity_m_s2"].get<double>(), 9.3);
  EXPECT_THAT(result->headline, HasSubstr("of them from the IMU"));
  const absl::StatusOr<std::vector<TimedPose>> trajectory = ReadTumTrajectory(dir / "out_blank" / "camera_trajectory.txt");
  ASSERT_TRUE(trajectory.ok()) << trajectory.status();
  std::vector<double> blank_differences_m;
  for (const TimedPose& pose : *trajectory) {
    const int64_t t = pose.timestamp_ns;
    if (t < timestamps[blank_first] || t >= timestamps[blank_first + kBlankFrames]) continue;
    if (auto it = built.find(t); it != built.end()) {
      blank_differences_m.push_back((it->second - pose.world_from_camera.translation).norm());
    }
  }
  ASSERT_GE(blank_differences_m.size(), kBlankFrames / 2u) << "the builder localized the blanked frames' originals";
  EXPECT_LT(*std::max_element(blank_differences_m.begin(), blank_differences_m.end()), 0.05)
      << "filled frames where the builder put the same frames (before blanking)";
  const std::string frames_csv = testing::ReadTextFile(dir / "out_blank" / "frames.csv");
  EXPECT_THAT(frames_csv, HasSubstr(",tracked,0,0,0,1\n")) << "filled frames: tracked, no inliers, inertial";
}

TEST(LocalizeRecordingStage, LocalizesTheScannedAisleAndNothingOfAnotherPlace) {
  testing::TempDir dir;
  // The revisit aisle walked once (half the rendering and building of both passes).
  absl::StatusOr<sim::SimConfig> config = slam::RevisitConfig();
  ASSERT_TRUE(config.ok()) << config.status();
  config->scan_path.passes = 1;
  ASSERT_TRUE(sim::GenerateCapture(*config, dir / "sim", {}, {}).ok());
  absl::StatusOr<RgbdScan> scan = ReadScan(dir / "sim" / "scan");
  ASSERT_TRUE(scan.ok()) << scan.status();
  slam::ModelBuilderOptions options;
  options.vocabulary_training_keyframes = 10;
  absl::StatusOr<slam::Model> model = slam::BuildModel(*scan, options, {});
  ASSERT_TRUE(model.ok()) << model.status();
  ASSERT_TRUE(slam::WriteModel(*model, dir / "build" / "model").ok());

  std::vector<cv::Mat> frames;
  std::vector<int64_t> timestamps;
  for (int i = 0; i < kRecordingFrames; ++i) {
    frames.push_back(cv::imread((scan->root / scan->frames[i].rgb_path).string(), cv::IMREAD_COLOR));
    timestamps.push_back(scan->frames[i].timestamp_ns);
  }
  WriteRecording(dir / "aisle", frames, timestamps, scan->camera);

  // The model as build-model's output folder, relative to the recording: found inside.
  const absl::StatusOr<StageResult> result =
      RunStage("localize-recording", ContextFor(dir / "aisle", dir / "out", {{"model", "../build"}}));
  ASSERT_TRUE(result.ok()) << result.status();
  const nlohmann::json& report = result->summary;
  std::cout << "localized " << report["frames"] << " frames: rate " << report["localization_rate"] << ", "
            << report["tracked"] << " tracked, " << report["frames_per_second"] << " frames/s\n";
  EXPECT_EQ(report["frames"], kRecordingFrames);
  EXPECT_GE(report["localization_rate"].get<double>(), 0.95);
  EXPECT_GE(report["tracked"].get<int>(), kRecordingFrames / 2) << "most frames need no full search";
  EXPECT_TRUE(report["warnings"].empty());
  EXPECT_GT(report["frames_per_second"].get<double>(), 0);
  const absl::StatusOr<std::vector<TimedPose>> trajectory = ReadTumTrajectory(dir / "out" / "camera_trajectory.txt");
  ASSERT_TRUE(trajectory.ok()) << trajectory.status();
  EXPECT_EQ(static_cast<int>(trajectory->size()), report["tracked"].get<int>() + report["relocalized"].get<int>());
  std::map<int64_t, Eigen::Vector3d> built;
  for (const TimedPose& pose : model->trajectory) built[pose.timestamp_ns] = pose.world_from_camera.translation;
  std::vector<double> differences_m;
  for (const TimedPose& pose : *trajectory) {
    if (auto it = built.find(pose.timestamp_ns); it != built.end()) {
      differences_m.push_back((it->second - pose.world_from_camera.translation).norm());
    }
  }
  EXPECT_GE(differences_m.size(), trajectory->size() - 2);
  EXPECT_LT(Median(differences_m), 0.02) << "where the builder put the same frames";
  const std::string frames_csv = testing::ReadTextFile(dir / "out" / "frames.csv");
  EXPECT_THAT(frames_csv, ::testing::StartsWith("timestamp_ns,status,inliers,matches,bridged,inertial\n"));
  EXPECT_EQ(std::count(frames_csv.begin(), frames_csv.end(), '\n'), kRecordingFrames + 1);
  ASSERT_EQ(result->outputs.size(), 3u);
  EXPECT_EQ(result->outputs[0], (std::pair<std::string, fs::path>("trajectory", "camera_trajectory.txt")));
  EXPECT_EQ(report["imu"]["used"], false);
  EXPECT_EQ(report["imu"]["reason"], "the recording has no imu stream");

  // The whole scan as a recording with the scanner's IMU (simulated from its true path) and
  // kBlankFrames frames in the middle blanked, a view the scan never had: vision loses them,
  // the IMU fills them, close to where the builder put those frames.
  ExpectBlankStretchFilledFromImu(dir.path(), *scan, built);

  // Another place: textured noise, 20 frames. It completes, localizes nothing, invents nothing.
  cv::RNG random(7);
  std::vector<cv::Mat> noise;
  for (int i = 0; i < 20; ++i) {
    cv::Mat frame(scan->camera.height, scan->camera.width, CV_8UC3);
    random.fill(frame, cv::RNG::UNIFORM, 0, 255);
    noise.push_back(frame);
  }
  WriteRecording(dir / "elsewhere", noise, std::vector<int64_t>(timestamps.begin(), timestamps.begin() + 20),
                 scan->camera);
  StageContext elsewhere = ContextFor(dir / "elsewhere", dir / "out_elsewhere", {});
  elsewhere.input_files["model"] = dir / "build" / "model";  // as the server passes it
  const absl::StatusOr<StageResult> lost = RunStage("localize-recording", elsewhere);
  ASSERT_TRUE(lost.ok()) << lost.status();
  EXPECT_EQ(lost->summary["localization_rate"].get<double>(), 0.0);
  EXPECT_EQ(lost->summary["lost"], 20);
  EXPECT_EQ(lost->summary["longest_loss"]["frames"], 20);
  EXPECT_EQ(lost->summary["model"]["source"], "job input 'model'");
  ASSERT_EQ(lost->summary["warnings"].size(), 1u);
  EXPECT_EQ(lost->summary["warnings"][0],
            "no frame of the recording localized in the model: is it a recording of this place?");
  EXPECT_THAT(lost->headline, HasSubstr("is it a recording of this place?"));
  const absl::StatusOr<std::vector<TimedPose>> none =
      ReadTumTrajectory(dir / "out_elsewhere" / "camera_trajectory.txt");
  ASSERT_TRUE(none.ok()) << none.status();
  EXPECT_TRUE(none->empty());

  // A video whose frames are not the calibrated size: bad input naming the video.
  std::vector<cv::Mat> small;
  for (int i = 0; i < 3; ++i) small.push_back(cv::Mat(120, 160, CV_8UC3, cv::Scalar(90, 90, 90)));
  WriteRecording(dir / "resized", small, std::vector<int64_t>(timestamps.begin(), timestamps.begin() + 3),
                 scan->camera);
  const absl::Status resized = RunStage("localize-recording", ContextFor(dir / "resized", dir / "out_resized",
                                                                         {{"model", (dir / "build").string()}}))
                                   .status();
  EXPECT_EQ(resized.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(resized.message()),
              HasSubstr("scene.avi: frame 0 is 160x120 but the scene camera calibration"));
}

TEST(LocalizeRecordingStage, WithoutAModelItSaysWhatToRun) {
  testing::TempDir dir;
  testing::WriteTinyRecording(dir / "rec");
  const absl::Status status = RunStage("localize-recording", ContextFor(dir / "rec", dir / "out", {})).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(status.message()), HasSubstr("run build-model first"));
  const absl::Status missing =
      RunStage("localize-recording", ContextFor(dir / "rec", dir / "out2", {{"model", "../nowhere"}})).status();
  EXPECT_TRUE(IsBadInput(missing)) << missing;
  EXPECT_THAT(std::string(missing.message()), HasSubstr("nowhere"));
  StageContext scan = ContextFor(dir / "rec", dir / "out3", {});
  scan.subject_kind = "scan";
  EXPECT_THAT(std::string(RunStage("localize-recording", scan).status().message()),
              HasSubstr("works on a recording, not a scan"));
}

TEST(LocalizeRecordingStage, ARecordingWithoutVideoOrCalibrationIsRefused) {
  testing::TempDir dir;
  testing::WriteTinyRecording(dir / "rec", {.with_video = false});
  const absl::Status status =
      RunStage("localize-recording", ContextFor(dir / "rec", dir / "out", {{"model", "../nowhere"}})).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(status.message()), HasSubstr("no scene video"));
}

TEST(LocalizeRecordingParameters, DefaultsAreTheLocalizersAndValuesAreBounded) {
  const absl::StatusOr<LocalizeRecordingParameters> defaults =
      LocalizeRecordingParametersFrom(nlohmann::json::object());
  ASSERT_TRUE(defaults.ok()) << defaults.status();
  const localization::LocalizerOptions localizer;
  EXPECT_TRUE(defaults->sequence.localizer.tracking);
  EXPECT_EQ(defaults->sequence.localizer.retrieval_candidates, localizer.retrieval_candidates);
  EXPECT_EQ(defaults->sequence.localizer.min_inliers, localizer.min_inliers);
  EXPECT_EQ(defaults->sequence.localizer.max_frames_per_anchor, localizer.max_frames_per_anchor);
  EXPECT_EQ(defaults->max_frames, 0);
  EXPECT_TRUE(defaults->sequence.localizer.guided_search);
  EXPECT_TRUE(defaults->sequence.localizer.search_backoff);
  EXPECT_EQ(defaults->sequence.localizer.guided_keyframes, localizer.guided_keyframes);
  EXPECT_TRUE(defaults->sequence.fill_backwards);
  EXPECT_EQ(defaults->sequence.max_fill_frames, localization::SequenceLocalizerOptions().max_fill_frames);
  const absl::StatusOr<LocalizeRecordingParameters> set = LocalizeRecordingParametersFrom(
      {{"tracking", "false"}, {"retrieval_candidates", 8}, {"min_inliers", "40"}, {"max_jump_m", 1.5}, {"scan_id", 2},
       {"guided_search", false}, {"guided_radius_px", 16}});
  ASSERT_TRUE(set.ok()) << set.status();
  EXPECT_FALSE(set->sequence.localizer.guided_search);
  EXPECT_DOUBLE_EQ(set->sequence.localizer.guided_radius_px, 16);
  EXPECT_FALSE(set->sequence.localizer.tracking);
  EXPECT_EQ(set->sequence.localizer.retrieval_candidates, 8);
  EXPECT_EQ(set->sequence.localizer.min_inliers, 40);
  EXPECT_DOUBLE_EQ(set->sequence.localizer.max_jump_m, 1.5);
  auto error = [](const nlohmann::json& p) {
    return std::string(LocalizeRecordingParametersFrom(p).status().message());
  };
  EXPECT_THAT(error({{"retrieval_candidate", 3}}), HasSubstr("unknown parameter 'retrieval_candidate'"));
  EXPECT_THAT(error({{"retrieval_candidates", 0}}), HasSubstr("'retrieval_candidates' must be in [1, 100]"));
  EXPECT_THAT(error({{"min_inliers", "many"}}), HasSubstr("'min_inliers' must be an integer"));
  EXPECT_THAT(error({{"tracking", "sometimes"}}), HasSubstr("tracking"));
  EXPECT_THAT(error({{"ransac_threshold_px", 0}}), HasSubstr("'ransac_threshold_px' must be in"));
  EXPECT_THAT(error({{"max_frames", -1}}), HasSubstr("max_frames"));
  EXPECT_THAT(error({{"guided_radius_px", 0}}), HasSubstr("'guided_radius_px' must be in"));
  EXPECT_THAT(error({{"guided_keyframes", 0}}), HasSubstr("'guided_keyframes' must be in [1, 100]"));
}

}  // namespace
}  // namespace a3d::workers

#include "workers/localize_recording_stage.h"

#include <algorithm>
#include <chrono>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/importers/detect.h"
#include "core/localization/inertial_fill.h"
#include "core/localization/sequence_localizer.h"
#include "core/scan/tum_format.h"
#include "core/slam/model.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d::workers {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

using localization::FrameLocalization;
using localization::FrameStatus;

constexpr int kProgressEveryFrames = 24;
constexpr double kLowRate = 0.5;

absl::Status ReadSequenceParameters(const json& p, localization::SequenceLocalizerOptions* o) {
  A3D_ASSIGN_OR_RETURN(o->fill_backwards, BoolParameter(p, "fill_backwards", o->fill_backwards));
  A3D_ASSIGN_OR_RETURN(o->correct_drift, BoolParameter(p, "correct_drift", o->correct_drift));
  A3D_ASSIGN_OR_RETURN(o->max_fill_frames, IntParameterIn(p, "max_fill_frames", o->max_fill_frames, 1, 10000));
  return absl::OkStatus();
}

absl::Status ReadLocalizerParameters(const json& p, localization::LocalizerOptions* o) {
  A3D_ASSIGN_OR_RETURN(o->tracking, BoolParameter(p, "tracking", o->tracking));
  A3D_ASSIGN_OR_RETURN(o->retrieval_candidates,
                       IntParameterIn(p, "retrieval_candidates", o->retrieval_candidates, 1, 100));
  A3D_ASSIGN_OR_RETURN(o->min_inliers, IntParameterIn(p, "min_inliers", o->min_inliers, 6, 10000));
  A3D_ASSIGN_OR_RETURN(o->tracking_min_inliers,
                       IntParameterIn(p, "tracking_min_inliers", o->tracking_min_inliers, 6, 10000));
  A3D_ASSIGN_OR_RETURN(o->max_frames_per_anchor,
                       IntParameterIn(p, "max_frames_per_anchor", o->max_frames_per_anchor, 1, 10000));
  A3D_ASSIGN_OR_RETURN(o->unverified_search_interval_frames,
                       IntParameterIn(p, "unverified_search_interval_frames", o->unverified_search_interval_frames, 1,
                                      10000));
  A3D_ASSIGN_OR_RETURN(o->ransac_threshold_px,
                       DoubleParameterIn(p, "ransac_threshold_px", o->ransac_threshold_px, 0.1, 100));
  A3D_ASSIGN_OR_RETURN(o->ransac_iterations, IntParameterIn(p, "ransac_iterations", o->ransac_iterations, 10, 100000));
  A3D_ASSIGN_OR_RETURN(o->match_ratio, DoubleParameterIn(p, "match_ratio", o->match_ratio, 0.1, 1));
  A3D_ASSIGN_OR_RETURN(o->sift.max_features, IntParameterIn(p, "max_features", o->sift.max_features, 100, 20000));
  A3D_ASSIGN_OR_RETURN(o->max_jump_m, DoubleParameterIn(p, "max_jump_m", o->max_jump_m, 0, 1000));
  A3D_ASSIGN_OR_RETURN(o->max_speed_m_s, DoubleParameterIn(p, "max_speed_m_s", o->max_speed_m_s, 0, 100));
  A3D_ASSIGN_OR_RETURN(o->search_width_px, IntParameterIn(p, "search_width_px", o->search_width_px, 64, 10000));
  A3D_ASSIGN_OR_RETURN(o->bridge_uncharted, BoolParameter(p, "bridge_uncharted", o->bridge_uncharted));
  A3D_ASSIGN_OR_RETURN(o->bridge_max_s, DoubleParameterIn(p, "bridge_max_s", o->bridge_max_s, 0, 600));
  A3D_ASSIGN_OR_RETURN(o->guided_search, BoolParameter(p, "guided_search", o->guided_search));
  A3D_ASSIGN_OR_RETURN(o->guided_search_first, BoolParameter(p, "guided_search_first", o->guided_search_first));
  A3D_ASSIGN_OR_RETURN(o->search_backoff, BoolParameter(p, "search_backoff", o->search_backoff));
  A3D_ASSIGN_OR_RETURN(o->guided_radius_px, DoubleParameterIn(p, "guided_radius_px", o->guided_radius_px, 1, 500));
  A3D_ASSIGN_OR_RETURN(o->guided_keyframes, IntParameterIn(p, "guided_keyframes", o->guided_keyframes, 1, 100));
  return absl::OkStatus();
}

// A model folder, or build-model's output folder with the model in model/ (what
// `a3d-worker run build-model --out DIR` leaves).
fs::path ModelFolder(const fs::path& path) {
  std::error_code error;
  if (!fs::exists(path / "model.json", error) && fs::exists(path / "model" / "model.json", error))
    return path / "model";
  return path;
}

// The scene video, decoded frame by frame into grey images of the calibrated size. OpenCV's
// exceptions end here.
class FrameReader {
 public:
  static absl::StatusOr<FrameReader> Open(const fs::path& video, const Camera& camera) {
    FrameReader reader(video, camera);
    try {
      reader.capture_->open(video.string(), cv::CAP_FFMPEG);
    } catch (const cv::Exception& e) {
      return absl::DataLossError(absl::StrCat(video.string(), ": cannot open the scene video: ", e.what()));
    }
    if (!reader.capture_->isOpened())
      return absl::DataLossError(absl::StrCat(video.string(), ": cannot open the scene video"));
    return reader;
  }

  // The next frame, or nullopt at the end of the video.
  absl::StatusOr<std::optional<features::GrayImage>> Next() {
    bool read = false;
    try {
      read = capture_->read(bgr_);
    } catch (const cv::Exception& e) {
      return absl::DataLossError(absl::StrCat(video_.string(), ": cannot decode frame ", index_, ": ", e.what()));
    }
    if (!read || bgr_.empty()) return std::optional<features::GrayImage>();
    if (bgr_.cols != camera_.width || bgr_.rows != camera_.height) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s: frame %d is %dx%d but the scene camera calibration (recording.json scene_camera) is %dx%d",
          video_.string(), index_, bgr_.cols, bgr_.rows, camera_.width, camera_.height));
    }
    if (bgr_.channels() == 1) {
      gray_ = bgr_;
    } else {
      cv::cvtColor(bgr_, gray_, bgr_.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
    }
    ++index_;
    features::GrayImage image{gray_.cols, gray_.rows, {}};
    image.pixels.resize(static_cast<size_t>(gray_.cols) * gray_.rows);
    for (int y = 0; y < gray_.rows; ++y)
      std::copy_n(gray_.ptr<uint8_t>(y), gray_.cols, &image.pixels[static_cast<size_t>(y) * gray_.cols]);
    return std::optional<features::GrayImage>(std::move(image));
  }

 private:
  FrameReader(fs::path video, const Camera& camera) : video_(std::move(video)), camera_(camera) {}
  fs::path video_;
  Camera camera_;
  std::unique_ptr<cv::VideoCapture> capture_ = std::make_unique<cv::VideoCapture>();
  cv::Mat bgr_, gray_;
  int index_ = 0;
};

struct Localized {
  std::vector<FrameLocalization> frames;
  double decode_s = 0;
  double localize_s = 0;
  bool video_one_frame_short = false;
  int backward_filled = 0;
  int drift_corrected = 0;
};

absl::StatusOr<Localized> LocalizeFrames(const StageContext& context, const Recording& recording,
                                         localization::SequenceLocalizer& localizer, int max_frames) {
  const std::vector<int64_t>& timestamps = recording.scene_video.frame_timestamps_ns;
  const size_t count = max_frames > 0 ? std::min<size_t>(timestamps.size(), max_frames) : timestamps.size();
  A3D_ASSIGN_OR_RETURN(FrameReader reader,
                       FrameReader::Open(recording.scene_video.video_path, *recording.scene_camera));
  Localized out;
  for (size_t i = 0; i < count; ++i) {
    A3D_RETURN_IF_ERROR(context.progress.CheckCancelled("localize-recording"));
    if (i % kProgressEveryFrames == 0) {
      context.progress.Report(0.05 + 0.9 * static_cast<double>(i) / count,
                              absl::StrFormat("frame %d of %d", i + 1, count));
    }
    const auto decode_start = StageClock::now();
    A3D_ASSIGN_OR_RETURN(std::optional<features::GrayImage> image, reader.Next());
    out.decode_s += SecondsSince(decode_start);
    if (!image) {
      // One frame fewer than timestamps is a container rounding (ingest accepts it too).
      if (i + 1 == timestamps.size()) {
        out.video_one_frame_short = true;
        break;
      }
      return absl::DataLossError(absl::StrCat(recording.scene_video.video_path.string(),
                                              ": the scene video decodes to ", i, " frames but the recording has ",
                                              timestamps.size(), " frame timestamps"));
    }
    const auto localize_start = StageClock::now();
    A3D_RETURN_IF_ERROR(localizer.Add(*image, timestamps[i]));
    out.localize_s += SecondsSince(localize_start);
  }
  // The backward fill and the drift correction revise earlier frames: results at the end.
  out.frames = localizer.results();
  out.backward_filled = localizer.backward_filled();
  out.drift_corrected = localizer.drift_corrected();
  return out;
}

// The longest run of consecutive lost frames, as report.json's "longest_loss" (null when no
// frame was lost). Its length in time runs from its first lost frame to the next frame (or,
// at the end of the recording, one median frame interval past its last).
json LongestLoss(const std::vector<FrameLocalization>& frames) {
  size_t best_first = 0, best_count = 0;
  for (const localization::LostRun& run : localization::LostRuns(frames)) {
    if (run.count > best_count) {
      best_first = run.first;
      best_count = run.count;
    }
  }
  if (best_count == 0) return nullptr;
  std::vector<int64_t> intervals;
  for (size_t i = 1; i < frames.size(); ++i) intervals.push_back(frames[i].timestamp_ns - frames[i - 1].timestamp_ns);
  std::nth_element(intervals.begin(), intervals.begin() + intervals.size() / 2, intervals.end());
  const int64_t median_interval_ns = intervals.empty() ? 0 : intervals[intervals.size() / 2];
  const size_t last = best_first + best_count - 1;
  const int64_t end_ns =
      last + 1 < frames.size() ? frames[last + 1].timestamp_ns : frames[last].timestamp_ns + median_interval_ns;
  return {{"frames", best_count},
          {"seconds", 1e-9 * static_cast<double>(end_ns - frames[best_first].timestamp_ns)},
          {"first_frame", best_first},
          {"last_frame", last},
          {"first_timestamp_ns", frames[best_first].timestamp_ns},
          {"last_timestamp_ns", frames[last].timestamp_ns}};
}

std::vector<std::string> Warnings(size_t frames, double rate) {
  if (frames == 0) return {"the recording has no scene frames to localize"};
  if (rate == 0) return {"no frame of the recording localized in the model: is it a recording of this place?"};
  if (rate < kLowRate) {
    return {
        absl::StrFormat("only %.1f %% of the frames localized in the model (below %.0f %%): is the recording of this "
                        "place, and does the model cover where the participant went?",
                        100 * rate, 100 * kLowRate)};
  }
  return {};
}

std::string FramesCsv(const std::vector<FrameLocalization>& frames) {
  std::string text = "timestamp_ns,status,inliers,matches,bridged,inertial\n";
  for (const FrameLocalization& frame : frames) {
    absl::StrAppend(&text, frame.timestamp_ns, ",", ToAbsl(localization::FrameStatusName(frame.status)), ",",
                    frame.inliers, ",", frame.matches, ",", frame.bridged ? 1 : 0, ",", frame.inertial ? 1 : 0, "\n");
  }
  return text;
}

const ExtraStream* FindImuStream(const Recording& recording) {
  for (const ExtraStream& stream : recording.streams) {
    if (stream.name == "imu") return &stream;
  }
  return nullptr;
}

json CalibrationJson(const localization::ImuCalibration& c) {
  const Eigen::AngleAxisd axis_angle(c.camera_from_imu);
  const Eigen::Vector3d gyro_bias_deg_s = c.gyro_bias_rad_s * (180 / M_PI);
  return {{"camera_from_imu_quaternion_wxyz",
           {c.camera_from_imu.w(), c.camera_from_imu.x(), c.camera_from_imu.y(), c.camera_from_imu.z()}},
          {"camera_from_imu_angle_deg", axis_angle.angle() * 180 / M_PI},
          {"gyro_bias_deg_s", {gyro_bias_deg_s.x(), gyro_bias_deg_s.y(), gyro_bias_deg_s.z()}},
          {"accel_bias_m_s2", {c.accel_bias_m_s2.x(), c.accel_bias_m_s2.y(), c.accel_bias_m_s2.z()}},
          {"gravity_m_s2", c.gravity_world_m_s2.norm()},
          {"rotation_windows", c.rotation_windows},
          {"rotation_residual_deg_s", c.rotation_residual_deg_s},
          {"rotation_excitation_deg_s", c.rotation_excitation_deg_s},
          {"accel_windows", c.accel_windows},
          {"accel_residual_m_s2", c.accel_residual_m_s2}};
}

json GapsJson(const std::vector<localization::InertialGap>& gaps) {
  json out = json::array();
  for (const localization::InertialGap& gap : gaps) {
    json entry = {{"first_frame", gap.first_frame}, {"frames", gap.frames}, {"seconds", gap.seconds},
                  {"filled", gap.filled}};
    if (gap.filled) {
      entry["replaced_frames"] = gap.replaced_frames;
      entry["end_rotation_mismatch_deg"] = gap.end_rotation_mismatch_deg;
      entry["anchor_position_rms_m"] = gap.anchor_position_rms_m;
    } else {
      entry["reason"] = gap.reason;
    }
    out.push_back(entry);
  }
  return out;
}

// The stretches between searches (InertialFillOptions::replace_drift): how many, how many
// replaced, the one-sided frames refused, and why the other stretches were kept.
json DriftJson(const localization::InertialFillReport& report) {
  int replaced = 0;
  json kept = json::object();
  for (const localization::InertialDriftStretch& stretch : report.drift) {
    if (stretch.replaced) {
      ++replaced;
    } else {
      kept[stretch.reason] = kept.value(stretch.reason, 0) + 1;
    }
  }
  return {{"stretches", report.drift.size()},
          {"replaced_stretches", replaced},
          {"replaced_frames", report.drift_replaced_frames},
          {"refused_frames", report.drift_refused_frames},
          {"kept", kept}};
}

// Fills what vision lost from the recording's IMU stream; the "imu" section of report.json.
// An IMU that cannot be used is a warning, never a failed job: the vision poses stand.
json FillFromImu(const Recording& recording, const LocalizeRecordingParameters& parameters,
                 std::vector<FrameLocalization>* frames, std::vector<std::string>* warnings) {
  const ExtraStream* stream = FindImuStream(recording);
  if (!parameters.imu) return {{"used", false}, {"reason", "turned off (parameter imu=false)"}};
  if (stream == nullptr) return {{"used", false}, {"reason", "the recording has no imu stream"}};
  absl::StatusOr<localization::ImuSamples> samples = localization::ImuSamplesFromStream(*stream);
  if (!samples.ok()) {
    warnings->push_back(absl::StrCat("the IMU stream was not used: ", samples.status().message()));
    return {{"used", false}, {"reason", std::string(samples.status().message())}};
  }
  json out = {{"samples", samples->samples.size()}, {"skipped_rows", samples->skipped_rows}};
  absl::StatusOr<localization::InertialFillReport> report =
      localization::FillLostFramesFromImu(frames, samples->samples, parameters.inertial);
  if (!report.ok()) {
    warnings->push_back(absl::StrCat("the IMU stream was not used: ", report.status().message()));
    out["used"] = false;
    out["reason"] = std::string(report.status().message());
    return out;
  }
  out["used"] = true;
  out["filled_frames"] = report->filled_frames;
  out["replaced_frames"] = report->replaced_frames;
  out["gaps"] = GapsJson(report->gaps);
  if (!report->gaps.empty() || parameters.inertial.replace_drift) {
    out["calibration"] = CalibrationJson(report->calibration);
  }
  if (parameters.inertial.replace_drift) out["drift"] = DriftJson(*report);
  return out;
}

absl::StatusOr<Recording> ReadRecordingToLocalize(const StageContext& context, const std::string& format) {
  A3D_ASSIGN_OR_RETURN(Recording recording, ImportRecording(context.input_dir, format, ImportOptions{}));
  if (!recording.scene_camera) {
    return absl::FailedPreconditionError(
        "the recording has no scene camera calibration (recording.json scene_camera): localization needs the "
        "intrinsics");
  }
  if (recording.scene_video.video_path.empty()) {
    return absl::FailedPreconditionError("the recording has no scene video: there are no frames to localize");
  }
  return recording;
}

}  // namespace

absl::StatusOr<LocalizeRecordingParameters> LocalizeRecordingParametersFrom(const json& p) {
  A3D_RETURN_IF_ERROR(CheckParameterKeys(
      p, {"model", "format", "tracking", "retrieval_candidates", "min_inliers", "tracking_min_inliers",
          "max_frames_per_anchor", "unverified_search_interval_frames", "ransac_threshold_px", "ransac_iterations", "match_ratio", "max_features",
          "max_jump_m", "max_speed_m_s", "search_width_px", "fill_backwards", "correct_drift", "max_fill_frames",
          "max_frames", "scan_id", "bridge_uncharted", "bridge_max_s", "guided_search", "guided_search_first", "search_backoff", "guided_radius_px", "guided_keyframes",
          "imu", "imu_max_gap_s", "imu_replace_drift",
          "imu_drift_max_s", "imu_drift_replace_above_deg"}));
  LocalizeRecordingParameters out;
  A3D_ASSIGN_OR_RETURN(out.model, StringParameter(p, "model", ""));
  A3D_ASSIGN_OR_RETURN(out.format, StringParameter(p, "format", out.format));
  A3D_RETURN_IF_ERROR(ReadSequenceParameters(p, &out.sequence));
  A3D_RETURN_IF_ERROR(ReadLocalizerParameters(p, &out.sequence.localizer));
  A3D_ASSIGN_OR_RETURN(out.max_frames, IntParameterIn(p, "max_frames", 0, 0, 100'000'000));
  A3D_ASSIGN_OR_RETURN(out.imu, BoolParameter(p, "imu", out.imu));
  A3D_ASSIGN_OR_RETURN(out.inertial.max_gap_s, DoubleParameterIn(p, "imu_max_gap_s", out.inertial.max_gap_s, 0, 600));
  A3D_ASSIGN_OR_RETURN(out.inertial.replace_drift, BoolParameter(p, "imu_replace_drift", out.inertial.replace_drift));
  A3D_ASSIGN_OR_RETURN(out.inertial.drift_max_s,
                       DoubleParameterIn(p, "imu_drift_max_s", out.inertial.drift_max_s, 0, 60));
  A3D_ASSIGN_OR_RETURN(out.inertial.drift_replace_above_deg,
                       DoubleParameterIn(p, "imu_drift_replace_above_deg", out.inertial.drift_replace_above_deg, 0, 10));
  // scan_id chooses the model on the server (server/README.md); the stage only checks it.
  A3D_ASSIGN_OR_RETURN(const int64_t scan_id, IntParameter(p, "scan_id", 0));
  if (scan_id < 0) return absl::InvalidArgumentError("parameter 'scan_id' must be a scan id (> 0)");
  return out;
}

absl::StatusOr<StageResult> RunLocalizeRecording(const StageContext& context) {
  A3D_ASSIGN_OR_RETURN(const LocalizeRecordingParameters parameters,
                       LocalizeRecordingParametersFrom(context.parameters));
  if (!context.subject_kind.empty() && context.subject_kind != "recording") {
    return absl::InvalidArgumentError(
        absl::StrCat("localize-recording works on a recording, not a ", context.subject_kind));
  }
  const auto start = StageClock::now();
  context.progress.Report(0.0, "reading the recording and the model");
  A3D_ASSIGN_OR_RETURN(const Recording recording, ReadRecordingToLocalize(context, parameters.format));
  std::optional<StageInput> model_input = FindStageInput(context, "model", parameters.model);
  if (!model_input) {
    return absl::FailedPreconditionError(
        "localize-recording needs a model: run build-model first (the server then passes the study's newest model) or "
        "give --param model=DIR");
  }
  const fs::path model_dir = ModelFolder(model_input->path);
  absl::StatusOr<slam::Model> model = slam::ReadModel(model_dir);
  if (!model.ok()) return Annotate(model.status(), absl::StrCat("model ", model_input->description));
  absl::StatusOr<std::unique_ptr<localization::SequenceLocalizer>> localizer =
      localization::SequenceLocalizer::Create(&*model, *recording.scene_camera, parameters.sequence);
  if (!localizer.ok()) return Annotate(localizer.status(), absl::StrCat("model ", model_input->description));
  const double read_s = SecondsSince(start);

  A3D_ASSIGN_OR_RETURN(Localized localized, LocalizeFrames(context, recording, **localizer, parameters.max_frames));
  context.progress.Report(0.95, "filling lost stretches from the IMU");
  std::vector<std::string> imu_warnings;
  const auto imu_start = StageClock::now();
  const json imu = FillFromImu(recording, parameters, &localized.frames, &imu_warnings);
  const double imu_s = SecondsSince(imu_start);
  context.progress.Report(0.96, "writing the trajectory");
  std::vector<TimedPose> poses;
  int counts[3] = {0, 0, 0};
  for (const FrameLocalization& frame : localized.frames) {
    ++counts[static_cast<int>(frame.status)];
    if (frame.status != FrameStatus::kLost) poses.push_back({frame.timestamp_ns, frame.world_from_camera});
  }
  A3D_RETURN_IF_ERROR(WriteFileAtomically(context.output_dir / "camera_trajectory.txt", FormatTumTrajectory(poses)));
  A3D_RETURN_IF_ERROR(WriteFileAtomically(context.output_dir / "frames.csv", FramesCsv(localized.frames)));

  const size_t frames = localized.frames.size();
  const double rate = frames > 0 ? static_cast<double>(poses.size()) / frames : 0.0;
  json report = {
      {"frames", frames},
      {"frame_timestamps", recording.scene_video.frame_timestamps_ns.size()},
      {"video_one_frame_short", localized.video_one_frame_short},
      {"tracked", counts[static_cast<int>(FrameStatus::kTracked)]},
      {"relocalized", counts[static_cast<int>(FrameStatus::kRelocalized)]},
      {"lost", counts[static_cast<int>(FrameStatus::kLost)]},
      {"localization_rate", rate},
      {"frames_per_second", localized.localize_s > 0 ? frames / localized.localize_s : 0.0},
      {"decode_seconds", localized.decode_s},
      {"localize_seconds", localized.localize_s},
      {"longest_loss", LongestLoss(localized.frames)},
      {"bridged", std::count_if(localized.frames.begin(), localized.frames.end(),
                                [](const FrameLocalization& frame) { return frame.bridged; })},
      {"guided", std::count_if(localized.frames.begin(), localized.frames.end(),
                               [](const FrameLocalization& frame) { return frame.guided; })},
      {"searches", std::count_if(localized.frames.begin(), localized.frames.end(),
                                 [](const FrameLocalization& frame) { return frame.searched; })},
      {"backward_filled", localized.backward_filled},
      {"drift_corrected", localized.drift_corrected},
      {"tracking", parameters.sequence.localizer.tracking},
      {"model",
       {{"source", model_input->description},
        {"keyframes", model->keyframes.size()},
        {"landmarks", model->landmarks.size()}}},
      {"scene_camera", {{"width", recording.scene_camera->width}, {"height", recording.scene_camera->height}}},
      {"inertial", std::count_if(localized.frames.begin(), localized.frames.end(),
                                 [](const FrameLocalization& frame) { return frame.inertial; })},
      {"imu", imu},
      {"warnings", Warnings(frames, rate)},
      {"timings_s", {{"read", read_s}, {"imu", imu_s}, {"total", SecondsSince(start)}}}};
  for (const std::string& warning : imu_warnings) report["warnings"].push_back(warning);
  A3D_RETURN_IF_ERROR(WriteFileAtomically(context.output_dir / "report.json", report.dump(2) + "\n"));

  StageResult result;
  result.summary = report;
  result.outputs = {{"trajectory", "camera_trajectory.txt"}, {"frames", "frames.csv"}, {"summary", "report.json"}};
  result.headline = absl::StrFormat(
      "%d of %d frames localized (%.1f %%): %d tracked (%d of them from the IMU), %d relocalized, %d lost; %.1f "
      "frames/s%s",
      poses.size(), frames, 100 * rate, counts[0], report["inertial"].get<int>(), counts[1], counts[2],
      report["frames_per_second"].get<double>(),
      report["warnings"].empty() ? "" : "; warning: " + report["warnings"][0].get<std::string>());
  return result;
}

}  // namespace a3d::workers

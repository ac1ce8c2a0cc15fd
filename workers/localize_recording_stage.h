#pragma once
// Stage "localize-recording" (issue 7): every scene-video frame of an ETG recording localized
// in a built model (core/localization/sequence_localizer.h over localizer.h: flow tracking
// of the matched landmarks, a full search through the model's retrieval index and PnP RANSAC
// with the scene camera's own model when tracking degrades, lost stretches filled backwards
// from the frame found again, drift of unconfirmed flow taken out). Writes
//   camera_trajectory.txt  TUM, world_from_camera of the localized frames only (what
//                          a3d-eval scores as localization/<P>/camera_trajectory.txt)
//   frames.csv             timestamp_ns,status,inliers,matches,bridged,inertial per frame
//   report.json            frames, tracked / relocalized / lost, localization_rate, frames
//                          per second, decode seconds, the longest loss, the model, warnings
// and returns them as outputs "trajectory", "frames" and "summary". A recording of another
// place completes with rate 0, an empty trajectory and a warning; no pose is invented.
//
// Input folder: the recording (neutral format or any importer's; the scene camera comes
// from it). The model: the job's input folder "model" (the server passes the study's newest
// model) or parameter `model` (a model folder, or build-model's output folder holding one;
// relative to the recording folder or absolute).
//
// Parameters (all optional): model, format (auto), tracking (true; false = a full search on
// every frame), retrieval_candidates (5), min_inliers (25), tracking_min_inliers (30),
// max_frames_per_anchor (10), unverified_search_interval_frames (3), ransac_threshold_px
// (4), ransac_iterations (300), match_ratio (0.8), max_features (1500), max_jump_m (0.5), max_speed_m_s (1.5), search_width_px (640),
// fill_backwards (true), correct_drift (true), max_fill_frames (48), max_frames (0: all),
// imu (true: fill lost stretches from the recording's "imu" stream when it has one,
// core/localization/inertial_fill.h), imu_max_gap_s (10), imu_replace_drift (true: the
// tracked frames between two searches get the IMU's poses where vision drifted from the
// gyroscope, InertialFillOptions::replace_drift), imu_drift_max_s (3),
// imu_drift_replace_above_deg (0.25), scan_id (read by the server only,
// to choose the model). Defaults are LocalizerOptions', SequenceLocalizerOptions' and
// InertialFillOptions'.
//
// With an IMU stream, frames.csv gains `inertial` (1: filled from the IMU) and report.json an
// "imu" section: whether it was used (or why not), the calibration it found, every lost
// stretch with whether it was filled or why not, and (imu_replace_drift) "drift": the
// stretches between searches, how many were replaced and why the others were kept. Without
// one the report says so.

#include <string>

#include "absl/status/statusor.h"
#include "core/localization/inertial_fill.h"
#include "core/localization/sequence_localizer.h"
#include "workers/stage.h"

namespace a3d::workers {

struct LocalizeRecordingParameters {
  std::string model;  // parameter `model`, empty when not given
  std::string format = "auto";
  localization::SequenceLocalizerOptions sequence;  // .localizer: the per-frame options
  int max_frames = 0;                               // 0: every frame
  bool imu = true;                                  // fill lost stretches from the IMU stream
  localization::InertialFillOptions inertial;
};

absl::StatusOr<LocalizeRecordingParameters> LocalizeRecordingParametersFrom(const nlohmann::json& parameters);

absl::StatusOr<StageResult> RunLocalizeRecording(const StageContext& context);

}  // namespace a3d::workers

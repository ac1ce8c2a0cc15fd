#pragma once
// The neutral ETG recording: what every importer produces and every later stage consumes.
// Timestamps are int64 nanoseconds on the recording device's clock; gaze is in pixels of
// the (distorted) scene video image. See docs/formats.md for the on-disk layout.

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "core/camera/camera.h"

namespace a3d {

// Per-eye data where the device provides it; NaN / nullopt fields are absent.
struct EyeSample {
  bool valid = false;
  std::optional<Eigen::Vector2d> gaze_px;          // monocular gaze point in the scene image
  double pupil_diameter_mm = std::numeric_limits<double>::quiet_NaN();
  std::optional<Eigen::Vector3d> gaze_origin_mm;   // eye position, device frame
  std::optional<Eigen::Vector3d> gaze_direction;   // unit vector, device frame
};

struct GazeSample {
  int64_t timestamp_ns = 0;
  // NaN when !valid; finite when valid (ValidateRecording enforces it).
  Eigen::Vector2d gaze_px = Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
  bool valid = false;
  std::optional<EyeSample> left;
  std::optional<EyeSample> right;
};

// Scene video frames. The video file may be absent (some public samples ship without it);
// the frame timestamps are still known then.
struct SceneVideo {
  std::filesystem::path video_path;  // empty when the video is not part of the recording
  std::vector<int64_t> frame_timestamps_ns;
  // Size of the scene image that gaze pixels refer to; 0 when unknown. Known more often
  // than the intrinsics (a video without calibration), so it is kept apart from them.
  int width = 0;
  int height = 0;
};

// Any further sampled signal (IMU, EDA, pupil, ...): one row of `columns` per timestamp.
struct ExtraStream {
  std::string name;                   // e.g. "imu", "eda"
  std::vector<std::string> columns;   // units in the names: "gyro_x_deg_s", "accel_x_m_s2"
  std::vector<int64_t> timestamps_ns;
  std::vector<double> values;         // row-major, timestamps_ns.size() x columns.size()
};

// Intervals the device detected or the user marked: "blink", "fixation", "saccade", "marker".
struct RecordingEvent {
  std::string kind;
  int64_t start_ns = 0;
  int64_t end_ns = 0;  // == start_ns for instantaneous markers
  std::string label;
};

struct Recording {
  std::string source_format;            // importer that produced it: "neon", "tobii_g2", ...
  std::string device;                   // free text, e.g. "Pupil Labs Neon 578846"
  // Calibrated intrinsics + distortion; nullopt when the source has none (never invented).
  // When set, its size equals scene_video.width/height.
  std::optional<Camera> scene_camera;
  SceneVideo scene_video;
  std::vector<GazeSample> gaze;
  std::vector<ExtraStream> streams;
  std::vector<RecordingEvent> events;
  std::map<std::string, std::string> metadata;  // source facts worth keeping (ids, versions)
};

// Checks what every consumer relies on: gaze and frame timestamps strictly increasing
// (non-decreasing for gaze), valid gaze finite, stream shapes consistent, events ordered
// (start <= end). Errors name the stream, the index and the field.
absl::Status ValidateRecording(const Recording& recording);

}  // namespace a3d

#pragma once
// Helpers shared by the device importers of core/importers/. Internal to the module: not
// installed, not included from outside core/importers/.

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <initializer_list>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/capture/recording.h"
#include "core/capture/video_probe.h"
#include "core/importers/importer.h"
#include "core/util/delimited_text.h"

namespace a3d::importer_internal {

// Pixel of a normalised scene-image point. Normalised (0, 0) and (1, 1) are the outer
// corners of the image; pixel centres are at integers (core/camera convention), so
// px = x * width - 0.5. With kBottom, y is flipped first (Pupil Core's norm_pos).
Eigen::Vector2d NormalizedToPixel(const Eigen::Vector2d& normalized, int width, int height,
                                  NormalizedYOrigin y_origin);

// `value` in `unit` as int64 nanoseconds; nullopt when not finite or out of range.
std::optional<int64_t> ToNanoseconds(double value, TimestampUnit unit);

// As ToNanoseconds, with errors "<where>: field <field> is NaN" / "... is out of range".
absl::StatusOr<int64_t> TimestampToNs(double value, TimestampUnit unit, absl::string_view where,
                                      absl::string_view field);

// "%.15g": file values read back as they were written (3.2, 484710855, 92458.245).
std::string FormatNumber(double value);

// InvalidArgument "<where>: field <field> is NaN" (or "is infinite") when any value is not
// finite. Used for samples the device marks valid.
absl::Status CheckFinite(std::initializer_list<double> values, absl::string_view where,
                         absl::string_view field);

// The number in `column` of `row`; NaN when the column is absent or the field empty (CSV
// exports leave optional values blank). Text that is not a number is an error naming the
// file, line and column.
absl::StatusOr<double> ReadOptionalDouble(const DelimitedTable& table,
                                          const DelimitedTable::Row& row,
                                          std::optional<int> column);

// Rejects a value below the previous one of the same stream. Equal values are accepted:
// exports repeat timestamps (binocular pairs, rounding). Message:
//   "<where>: <field> 3.2 is earlier than the previous 3.4"
class MonotonicCheck {
 public:
  explicit MonotonicCheck(std::string field) : field_(std::move(field)) {}
  absl::Status Check(double value, absl::string_view where);

 private:
  std::string field_;
  std::optional<double> previous_;
};

// An extra stream with its columns (units in the names) and no rows yet.
ExtraStream MakeStream(std::string name, std::vector<std::string> columns);
// The streams several devices record, with the project's column names.
ExtraStream GazePoint3dStream();    // "gaze_point_3d": gaze_point_{x,y,z}_mm
ExtraStream AccelerometerStream();  // "accelerometer": accel_{x,y,z}_m_s2
ExtraStream GyroscopeStream();      // "gyroscope": gyro_{x,y,z}_deg_s
// Moves `stream` into the recording unless it has no rows.
void AddStreamIfNotEmpty(ExtraStream stream, Recording* recording);
// Appends one row; `values` must have one entry per column (checked).
void AppendStreamRow(int64_t timestamp_ns, std::initializer_list<double> values,
                     ExtraStream* stream);

// Timestamps of frames 0..frame_count-1 at a constant rate, frame 0 at `first_frame_ns`.
std::vector<int64_t> FrameTimestampsFromRate(int64_t frame_count, double fps,
                                             int64_t first_frame_ns);

// Frame timestamps from the samples that reference frames: frame k gets the timestamp of the
// first sample whose frame index is k. Frames no sample references are interpolated linearly
// between their referenced neighbours; those before the first or after the last referenced
// frame are extrapolated by 1/fps (or, when fps <= 0, by the mean spacing of the referenced
// frames). `frame_count` 0 means "up to the highest referenced index". Errors (named after
// `source`) when the result is not strictly increasing or a reference is out of range.
absl::StatusOr<std::vector<int64_t>> FrameTimestampsFromReferences(
    const std::map<int64_t, int64_t>& first_timestamp_ns_by_frame, int64_t frame_count, double fps,
    absl::string_view source);

// The scene image the gaze is normalised to, and the video when there is one.
struct SceneGeometry {
  std::optional<VideoInfo> video;  // set when `video_path` was given and probed
  std::optional<std::filesystem::path> video_path;
  int width = 0;
  int height = 0;
};

// Image size for normalised→pixel conversion, in order of precedence: the video (probed,
// so a truncated video is a DataLoss error), ImportOptions::scene_camera, the device's own
// calibration, the device's documented default size. FailedPrecondition naming `source` and
// telling how to give the size when none is known.
absl::StatusOr<SceneGeometry> ResolveSceneGeometry(
    const std::optional<std::filesystem::path>& video_path, const ImportOptions& options,
    const std::optional<Camera>& device_camera,
    std::optional<std::pair<int, int>> device_default_size, absl::string_view source);

// Sets recording->scene_video.width/height to the scene size and recording->scene_camera to
// ImportOptions::scene_camera, else the device calibration (rescaled to the scene size),
// else nothing: intrinsics are never invented. metadata["scene_camera_source"] says which
// ("options", "device", "none").
void AssignSceneCamera(const ImportOptions& options, const std::optional<Camera>& device_camera,
                       const SceneGeometry& scene, Recording* recording);

// Sorts events by start, sets the scene video path, runs ValidateRecording (errors prefixed
// by `source`) and returns the recording.
absl::StatusOr<Recording> FinishRecording(const SceneGeometry& scene, absl::string_view source,
                                          Recording recording);

}  // namespace a3d::importer_internal

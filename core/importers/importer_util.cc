#include "core/importers/importer_util.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/util/logging.h"
#include "core/util/status.h"

namespace a3d::importer_internal {
namespace {

double NanosecondsPerUnit(TimestampUnit unit) {
  switch (unit) {
    case TimestampUnit::kSeconds:
      return 1e9;
    case TimestampUnit::kMilliseconds:
      return 1e6;
    case TimestampUnit::kMicroseconds:
      return 1e3;
    case TimestampUnit::kNanoseconds:
      return 1.0;
  }
  return 1.0;
}

// Fills frames [first, last] that have no reference between the referenced frames.
void InterpolateGaps(const std::vector<bool>& referenced, std::vector<double>* times_ns) {
  std::optional<size_t> previous;
  for (size_t k = 0; k < referenced.size(); ++k) {
    if (!referenced[k]) continue;
    if (previous && k > *previous + 1) {
      const double step = ((*times_ns)[k] - (*times_ns)[*previous]) / (k - *previous);
      for (size_t j = *previous + 1; j < k; ++j) {
        (*times_ns)[j] = (*times_ns)[*previous] + step * (j - *previous);
      }
    }
    previous = k;
  }
}

}  // namespace

Eigen::Vector2d NormalizedToPixel(const Eigen::Vector2d& normalized, int width, int height,
                                  NormalizedYOrigin y_origin) {
  const double y_top =
      y_origin == NormalizedYOrigin::kBottom ? 1.0 - normalized.y() : normalized.y();
  return Eigen::Vector2d(normalized.x() * width - 0.5, y_top * height - 0.5);
}

std::optional<int64_t> ToNanoseconds(double value, TimestampUnit unit) {
  const double ns = value * NanosecondsPerUnit(unit);
  // 9.2e18 is just inside int64; beyond it llround is undefined.
  if (!std::isfinite(ns) || std::abs(ns) > 9.2e18) return std::nullopt;
  return static_cast<int64_t>(std::llround(ns));
}

absl::StatusOr<int64_t> TimestampToNs(double value, TimestampUnit unit, absl::string_view where,
                                      absl::string_view field) {
  A3D_RETURN_IF_ERROR(CheckFinite({value}, where, field));
  const std::optional<int64_t> ns = ToNanoseconds(value, unit);
  if (!ns) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": field ", field, " ",
                                                   FormatNumber(value),
                                                   " is out of the int64 nanosecond range"));
  }
  return *ns;
}

std::string FormatNumber(double value) { return absl::StrFormat("%.15g", value); }

absl::Status CheckFinite(std::initializer_list<double> values, absl::string_view where,
                         absl::string_view field) {
  for (double value : values) {
    if (std::isnan(value)) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": field ", field, " is NaN"));
    }
    if (!std::isfinite(value)) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": field ", field, " is infinite"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<double> ReadOptionalDouble(const DelimitedTable& table,
                                          const DelimitedTable::Row& row,
                                          std::optional<int> column) {
  if (!column || static_cast<size_t>(*column) >= row.fields.size() || row.fields[*column].empty()) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  return table.GetDouble(row, *column);
}

absl::Status MonotonicCheck::Check(double value, absl::string_view where) {
  if (previous_ && value < *previous_) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": ", field_, " ", FormatNumber(value),
                                                   " is earlier than the previous ",
                                                   FormatNumber(*previous_)));
  }
  previous_ = value;
  return absl::OkStatus();
}

ExtraStream MakeStream(std::string name, std::vector<std::string> columns) {
  ExtraStream stream;
  stream.name = std::move(name);
  stream.columns = std::move(columns);
  return stream;
}

ExtraStream GazePoint3dStream() {
  return MakeStream("gaze_point_3d", {"gaze_point_x_mm", "gaze_point_y_mm", "gaze_point_z_mm"});
}

ExtraStream AccelerometerStream() {
  return MakeStream("accelerometer", {"accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2"});
}

ExtraStream GyroscopeStream() {
  return MakeStream("gyroscope", {"gyro_x_deg_s", "gyro_y_deg_s", "gyro_z_deg_s"});
}

void AddStreamIfNotEmpty(ExtraStream stream, Recording* recording) {
  if (!stream.timestamps_ns.empty()) recording->streams.push_back(std::move(stream));
}

void AppendStreamRow(int64_t timestamp_ns, std::initializer_list<double> values,
                     ExtraStream* stream) {
  A3D_CHECK(values.size() == stream->columns.size());
  stream->timestamps_ns.push_back(timestamp_ns);
  stream->values.insert(stream->values.end(), values.begin(), values.end());
}

std::vector<int64_t> FrameTimestampsFromRate(int64_t frame_count, double fps,
                                             int64_t first_frame_ns) {
  std::vector<int64_t> timestamps_ns;
  if (fps <= 0) return timestamps_ns;
  timestamps_ns.reserve(static_cast<size_t>(std::max<int64_t>(frame_count, 0)));
  for (int64_t k = 0; k < frame_count; ++k) {
    timestamps_ns.push_back(first_frame_ns + std::llround(k * 1e9 / fps));
  }
  return timestamps_ns;
}

absl::StatusOr<std::vector<int64_t>> FrameTimestampsFromReferences(
    const std::map<int64_t, int64_t>& first_timestamp_ns_by_frame, int64_t frame_count, double fps,
    absl::string_view source) {
  if (first_timestamp_ns_by_frame.empty()) return std::vector<int64_t>();
  const auto [first_frame, first_ns] = *first_timestamp_ns_by_frame.begin();
  const auto [last_frame, last_ns] = *first_timestamp_ns_by_frame.rbegin();
  if (first_frame < 0 || (frame_count > 0 && last_frame >= frame_count)) {
    return absl::InvalidArgumentError(
        absl::StrCat(source, ": frame index ", first_frame < 0 ? first_frame : last_frame,
                     " is outside the scene video's ", frame_count, " frames"));
  }
  if (frame_count == 0) frame_count = last_frame + 1;
  double period_ns = fps > 0 ? 1e9 / fps : 0.0;
  if (period_ns == 0.0 && last_frame > first_frame) {
    period_ns = static_cast<double>(last_ns - first_ns) / (last_frame - first_frame);
  }
  if (period_ns == 0.0 && frame_count > 1) {
    return absl::FailedPreconditionError(absl::StrCat(
        source, ": one frame is referenced and the frame rate is unknown; cannot time the ",
        frame_count, " frames (give the scene video)"));
  }
  std::vector<double> times_ns(static_cast<size_t>(frame_count), 0.0);
  std::vector<bool> referenced(times_ns.size(), false);
  for (const auto& [frame, ns] : first_timestamp_ns_by_frame) {
    times_ns[frame] = static_cast<double>(ns);
    referenced[frame] = true;
  }
  InterpolateGaps(referenced, &times_ns);
  for (int64_t k = 0; k < first_frame; ++k) times_ns[k] = first_ns - period_ns * (first_frame - k);
  for (int64_t k = last_frame + 1; k < frame_count; ++k) {
    times_ns[k] = last_ns + period_ns * (k - last_frame);
  }
  std::vector<int64_t> timestamps_ns(times_ns.size());
  for (size_t k = 0; k < times_ns.size(); ++k) {
    timestamps_ns[k] = std::llround(times_ns[k]);
    if (k > 0 && timestamps_ns[k] <= timestamps_ns[k - 1]) {
      return absl::InvalidArgumentError(
          absl::StrCat(source, ": frame ", k, " would be timed at ", timestamps_ns[k],
                       " ns, not after frame ", k - 1, " (", timestamps_ns[k - 1],
                       " ns): its first sample shares the previous frame's timestamp"));
    }
  }
  return timestamps_ns;
}

absl::StatusOr<SceneGeometry> ResolveSceneGeometry(
    const std::optional<std::filesystem::path>& video_path, const ImportOptions& options,
    const std::optional<Camera>& device_camera,
    std::optional<std::pair<int, int>> device_default_size, absl::string_view source) {
  SceneGeometry scene;
  if (video_path) {
    A3D_ASSIGN_OR_RETURN(VideoInfo info, ProbeVideo(*video_path));
    scene.width = info.width;
    scene.height = info.height;
    scene.video = std::move(info);
    scene.video_path = *video_path;
  } else if (options.scene_camera) {
    scene.width = options.scene_camera->width;
    scene.height = options.scene_camera->height;
  } else if (device_camera) {
    scene.width = device_camera->width;
    scene.height = device_camera->height;
  } else if (device_default_size) {
    std::tie(scene.width, scene.height) = *device_default_size;
  } else {
    return absl::FailedPreconditionError(
        absl::StrCat(source,
                     ": the scene image size is unknown (no scene video found), so normalised gaze "
                     "cannot be converted to pixels; give the video (ImportOptions::video_path, "
                     "--video) or a scene camera (ImportOptions::scene_camera)"));
  }
  if (scene.width <= 0 || scene.height <= 0) {
    return absl::InvalidArgumentError(absl::StrCat(source, ": scene image size ", scene.width, "x",
                                                   scene.height, " is not positive"));
  }
  return scene;
}

void AssignSceneCamera(const ImportOptions& options, const std::optional<Camera>& device_camera,
                       const SceneGeometry& scene, Recording* recording) {
  recording->scene_video.width = scene.width;
  recording->scene_video.height = scene.height;
  Camera camera;
  if (options.scene_camera) {
    camera = *options.scene_camera;
    recording->metadata["scene_camera_source"] = "options";
  } else if (device_camera) {
    camera = *device_camera;
    recording->metadata["scene_camera_source"] = "device";
  } else {
    // No intrinsics anywhere: keep only the image size. Inventing a camera here would let
    // later metric stages use a guess as if it were a calibration.
    recording->metadata["scene_camera_source"] = "none";
    recording->scene_camera.reset();
    return;
  }
  if (camera.width > 0 && camera.height > 0 &&
      (camera.width != scene.width || camera.height != scene.height)) {
    camera = camera.Scaled(scene.width, scene.height);
  }
  recording->scene_camera = camera;
}

absl::StatusOr<Recording> FinishRecording(const SceneGeometry& scene, absl::string_view source,
                                          Recording recording) {
  std::stable_sort(
      recording.events.begin(), recording.events.end(),
      [](const RecordingEvent& a, const RecordingEvent& b) { return a.start_ns < b.start_ns; });
  if (scene.video_path) recording.scene_video.video_path = *scene.video_path;
  A3D_RETURN_IF_ERROR(Annotate(ValidateRecording(recording),
                               absl::StrCat(source, ": imported recording is inconsistent")));
  return recording;
}

}  // namespace a3d::importer_internal

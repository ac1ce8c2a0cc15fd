#include "core/capture/recording.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "core/util/status.h"

namespace a3d {
namespace {

absl::Status ValidateGaze(const std::vector<GazeSample>& gaze) {
  for (size_t i = 0; i < gaze.size(); ++i) {
    const GazeSample& sample = gaze[i];
    if (i > 0 && sample.timestamp_ns < gaze[i - 1].timestamp_ns) {
      return absl::InvalidArgumentError(absl::StrCat(
          "gaze sample ", i, ": timestamp_ns ", sample.timestamp_ns,
          " is earlier than the previous sample's ", gaze[i - 1].timestamp_ns));
    }
    if (sample.valid && !sample.gaze_px.allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "gaze sample ", i, ": marked valid but gaze_px (", sample.gaze_px.x(), ", ",
          sample.gaze_px.y(), ") is not finite"));
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateStrictlyIncreasing(const std::vector<int64_t>& timestamps_ns,
                                        std::string_view what) {
  for (size_t i = 1; i < timestamps_ns.size(); ++i) {
    if (timestamps_ns[i] <= timestamps_ns[i - 1]) {
      return absl::InvalidArgumentError(absl::StrCat(
          ToAbsl(what), " ", i, ": timestamp_ns ", timestamps_ns[i], " is not after the previous ",
          timestamps_ns[i - 1]));
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateStream(const ExtraStream& stream) {
  if (stream.name.empty()) return absl::InvalidArgumentError("extra stream without a name");
  if (stream.values.size() != stream.timestamps_ns.size() * stream.columns.size()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "stream '", stream.name, "': ", stream.values.size(), " values for ",
        stream.timestamps_ns.size(), " timestamps x ", stream.columns.size(), " columns"));
  }
  for (size_t i = 1; i < stream.timestamps_ns.size(); ++i) {
    if (stream.timestamps_ns[i] < stream.timestamps_ns[i - 1]) {
      return absl::InvalidArgumentError(absl::StrCat("stream '", stream.name, "' sample ", i,
                                                     ": timestamp_ns goes backwards"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status ValidateRecording(const Recording& recording) {
  A3D_RETURN_IF_ERROR(ValidateGaze(recording.gaze));
  A3D_RETURN_IF_ERROR(
      ValidateStrictlyIncreasing(recording.scene_video.frame_timestamps_ns, "scene frame"));
  const SceneVideo& video = recording.scene_video;
  if (video.width < 0 || video.height < 0 || (video.width == 0) != (video.height == 0)) {
    return absl::InvalidArgumentError(absl::StrCat("scene image size ", video.width, "x", video.height, " is invalid"));
  }
  if (recording.scene_camera) {
    const Camera& camera = *recording.scene_camera;
    A3D_RETURN_IF_ERROR(Annotate(camera.Validate(), "scene camera"));
    if (camera.width != video.width || camera.height != video.height) {
      return absl::InvalidArgumentError(absl::StrCat("scene camera is ", camera.width, "x", camera.height,
                                                     " but the scene image is ", video.width, "x", video.height));
    }
  }
  for (const ExtraStream& stream : recording.streams) A3D_RETURN_IF_ERROR(ValidateStream(stream));
  for (size_t i = 0; i < recording.events.size(); ++i) {
    const RecordingEvent& event = recording.events[i];
    if (event.end_ns < event.start_ns) {
      return absl::InvalidArgumentError(absl::StrCat("event ", i, " (", event.kind,
                                                     "): end_ns is before start_ns"));
    }
  }
  return absl::OkStatus();
}

}  // namespace a3d

#pragma once
// The frames of a scan that ROI polygons refer to (their `frame_index`): the HD stream's
// (hd_rgb.txt) or the colour camera's (rgb.txt), with the camera that took them and their
// poses from the colour camera's trajectory. Shared by detect-rois and project-rois.

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/camera/camera.h"
#include "core/geometry/rigid3.h"
#include "core/scan/scan_reader.h"
#include "core/scan/tum_format.h"

namespace a3d::workers {

struct FrameSource {
  std::string name;  // "hd_rgb" or "rgb"
  std::string list;  // "hd_rgb.txt", "rgb.txt"
  Camera camera;
  Rigid3d rgb_from_frame;  // identity for the colour camera
  std::vector<TimedFile> frames;
};

// `source`: "auto" (hd_rgb when the scan has an HD stream, else rgb), "hd_rgb" or "rgb".
// FailedPrecondition for hd_rgb on a scan without one. `stage` names the caller in errors.
absl::StatusOr<FrameSource> ReadFrameSource(const std::filesystem::path& scan_dir, const std::string& source,
                                            const std::string& stage);

// The same from a scan already read.
FrameSource FrameSourceOf(const RgbdScan& scan);

// The pose of frame `index` of `source`: the colour camera's `trajectory` interpolated at
// the frame's time (nullopt beyond max_pose_gap_ns from a pose), composed with
// rgb_from_frame.
std::optional<Rigid3d> WorldFromFrame(const FrameSource& source, const std::vector<TimedPose>& trajectory, size_t index,
                                      int64_t max_pose_gap_ns);

}  // namespace a3d::workers

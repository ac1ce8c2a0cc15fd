#pragma once
// The TUM RGB-D benchmark layout (https://cvg.cit.tum.de/data/datasets/rgbd-dataset):
//   rgb.txt, depth.txt   "timestamp filename" per line, '#' comments
//   groundtruth.txt      "timestamp tx ty tz qx qy qz qw", world_from_camera, metres
// plus our camera.json (camera_json.h). Timestamps are decimal seconds in the files and
// int64 ns in memory; they must strictly increase. An uncommented first line starting with
// "timestamp" is taken as a header and skipped (some copies drop the '#').
// Errors name the file, the line and the field:
//   rgb.txt:7: expected 'timestamp filename' (2 fields), found 3: "..."

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/rigid3.h"
#include "core/scan/scan.h"
#include "core/scan/scan_reader.h"
#include "core/scan/scan_text.h"

namespace a3d {

inline constexpr std::string_view kTumRgbListName = "rgb.txt";
inline constexpr std::string_view kTumDepthListName = "depth.txt";
inline constexpr std::string_view kTumGroundTruthName = "groundtruth.txt";

absl::StatusOr<std::vector<TimedFile>> ParseTumFileList(std::string_view content,
                                                        std::string_view source_name);
absl::StatusOr<std::vector<TimedFile>> ReadTumFileList(const std::filesystem::path& path);
// `description` becomes the first comment line, as in TUM's files ("color images").
std::string FormatTumFileList(const std::vector<TimedFile>& files, std::string_view description);

absl::StatusOr<std::vector<TimedPose>> ParseTumTrajectory(std::string_view content,
                                                          std::string_view source_name);
absl::StatusOr<std::vector<TimedPose>> ReadTumTrajectory(const std::filesystem::path& path);
std::string FormatTumTrajectory(const std::vector<TimedPose>& poses);

// world_from_camera from the 7 fields "tx ty tz qx qy qz qw" starting at line.fields[first]
// (the caller checked the field count). Errors start with `where` and name the field.
absl::StatusOr<Rigid3d> ParseTumPoseFields(const TextLine& line, size_t first,
                                           std::string_view where);

// Reads rgb.txt, depth.txt, optional groundtruth.txt and camera.json (Kinect defaults, depth
// scale 5000, when absent) and associates colour with depth. Does not look at the images.
absl::StatusOr<RgbdScan> ReadTumScan(const std::filesystem::path& dir,
                                     const ScanReadOptions& options = {});

// Writes rgb.txt, depth.txt, camera.json, groundtruth.txt (when the trajectory is not
// empty) and the HD image list into `dir`, each file atomically. Image paths are written
// as they are (relative to scan.root) and images are NOT copied: write into scan.root, or
// copy the images yourself. Frames are not written; readers re-associate by timestamp.
absl::Status WriteTumScan(const RgbdScan& scan, const std::filesystem::path& dir);

}  // namespace a3d

#pragma once
// The "image folders" layout of Open3D / Redwood / ICL-NUIM samples:
//   image/ | color/ | rgb/   colour images (.jpg, .jpeg, .png)
//   depth/                   16-bit depth PNGs
//   trajectory.log | open3d_trajectory.log   optional poses (trajectory_log.h), or
//   pose.txt                 optional ICL-style poses, one "tx ty tz qx qy qz qw" per frame
//   camera.json              optional intrinsics (camera_json.h)
// Colour and depth pair by file stem ("00012.jpg" with "00012.png"); frames are ordered by
// natural sort of the stems (so "10" follows "9") and frame k gets the synthesised
// timestamp k / 30 s, since these folders carry no time (RgbdScan::timestamps_synthesized).
//
// Defaults without camera.json: when pose.txt is present the folder is taken to be
// ICL-NUIM (fx=481.2 fy=-480 cx=319.5 cy=239.5, depth scale 5000); otherwise the Kinect
// default (f=525, cx=319.5 cy=239.5) with millimetre depth (scale 1000), as in Redwood.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "core/scan/scan.h"
#include "core/scan/scan_reader.h"

namespace a3d {

inline constexpr int64_t kSynthesizedFrameRateHz = 30;

// k / 30 s in ns, computed per frame so there is no accumulated rounding.
int64_t SynthesizedTimestampNs(int64_t frame_index);

// The colour sub-folder name ("image", "color" or "rgb", first found) when `dir` also has
// depth/; nullopt when `dir` is not an image-folder scan.
std::optional<std::string> FindImageFolderColourDir(const std::filesystem::path& dir);

// Natural order: digit runs compare by value ("2.png" < "10.png"), the rest bytewise.
bool NaturalLess(std::string_view a, std::string_view b);

absl::StatusOr<RgbdScan> ReadImageFolderScan(const std::filesystem::path& dir,
                                             const ScanReadOptions& options = {});

}  // namespace a3d

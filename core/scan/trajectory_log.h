#pragma once
// Open3D / ICL-NUIM / Redwood "trajectory.log": per pose a metadata line "id id next"
// (Open3D writes "i i i+1") followed by the 4 rows of a 4x4 world_from_camera matrix
// (metres, OpenCV camera axes). Every matrix is validated: finite, rotation orthonormal
// (|R^T R - I| <= 1e-4 per entry, det > 0), last row 0 0 0 1. Errors name file and line:
//   trajectory.log:1053: frame 210: incomplete matrix, the file ends after 2 of 4 rows

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/rigid3.h"

namespace a3d {

inline constexpr std::string_view kTrajectoryLogName = "trajectory.log";
// Entry-wise tolerance of R^T R = I; the files carry 8 decimals, so 1e-4 passes real data
// and still rejects a scaled or sheared matrix.
inline constexpr double kRotationOrthonormalTolerance = 1e-4;

struct LogPose {
  int64_t frame_id = 0;  // first number of the metadata line: the frame index in the sequence
  Rigid3d world_from_camera;
};

// Fails on an empty file: a trajectory without poses is a broken export, not "no poses".
absl::StatusOr<std::vector<LogPose>> ParseTrajectoryLog(std::string_view content,
                                                        std::string_view source_name);
absl::StatusOr<std::vector<LogPose>> ReadTrajectoryLog(const std::filesystem::path& path);

// Metadata "id id id+1" and the matrix rows, numbers written losslessly.
std::string FormatTrajectoryLog(const std::vector<LogPose>& poses);
absl::Status WriteTrajectoryLog(const std::filesystem::path& path,
                                const std::vector<LogPose>& poses);

}  // namespace a3d

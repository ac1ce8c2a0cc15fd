#pragma once
// `a3d inspect PATH`: what a scan folder or an ETG recording holds.

#include <filesystem>
#include <optional>
#include <string>

#include "absl/status/statusor.h"

namespace a3d::cli {

struct InspectOptions {
  std::filesystem::path path;
  std::string format = "auto";     // "auto", "scan", or a recording format name
  std::optional<std::filesystem::path> video_path;
  bool decode_video = false;       // decode every frame (exact count, detects truncation)
  bool json = false;
};

// The report as text or JSON; an error names the file, the line or record and the field.
absl::StatusOr<std::string> RunInspect(const InspectOptions& options);

}  // namespace a3d::cli

#pragma once
// `a3d import PATH --out DIR`: converts a device recording into the neutral format.

#include <filesystem>
#include <optional>
#include <string>

#include "absl/status/statusor.h"

namespace a3d::cli {

struct ImportCommandOptions {
  std::filesystem::path path;
  std::filesystem::path out;
  std::string format = "auto";
  std::optional<std::filesystem::path> video_path;
  bool overwrite = false;
  bool copy_video = true;
};

// A one-line confirmation ("wrote N gaze samples ... to DIR").
absl::StatusOr<std::string> RunImport(const ImportCommandOptions& options);

}  // namespace a3d::cli

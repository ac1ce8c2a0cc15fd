#pragma once
// Whole-file reads and atomic writes. Errors name the path and the OS reason.

#include <filesystem>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"

namespace a3d {

absl::StatusOr<std::string> ReadFileToString(const std::filesystem::path& path);

// Reads a gzip-compressed file (or a plain file: zlib passes those through). A truncated
// or corrupt stream is an error naming the path.
absl::StatusOr<std::string> ReadGzipFileToString(const std::filesystem::path& path);

// Writes to a temporary file beside `path`, then renames it over `path`, so readers see the
// old content or the new, never half a file.
absl::Status WriteFileAtomically(const std::filesystem::path& path, std::string_view content);

// Fails with NotFound naming `what` when `path` does not exist.
absl::Status CheckExists(const std::filesystem::path& path, std::string_view what);

}  // namespace a3d

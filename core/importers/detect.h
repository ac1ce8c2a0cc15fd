#pragma once
// Recognises which device or tool wrote a recording and dispatches to its importer.

#include <filesystem>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/importers/importer.h"

namespace a3d {

// Format names accepted by ImportRecording and `a3d inspect --format`.
const std::vector<std::string>& RecordingFormatNames();  // "neutral", "neon", ...

// The format of `path`, from the files it holds; NotFound listing what was looked for when
// nothing matches.
absl::StatusOr<std::string> DetectRecordingFormat(const std::filesystem::path& path);

// Imports `path` as `format` ("auto" detects). The neutral format is read as it is.
absl::StatusOr<Recording> ImportRecording(const std::filesystem::path& path, const std::string& format,
                                          const ImportOptions& options);

}  // namespace a3d

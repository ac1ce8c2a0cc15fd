#pragma once
// Helpers for the importer tests: gzip files, test videos, corrupted copies.

#include <filesystem>
#include <string>

#include "absl/strings/string_view.h"
#include "core/capture/recording.h"

namespace a3d::testing {

// Writes `content` gzip-compressed (as the Tobii glasses write their .gz streams).
void WriteGzipFile(const std::filesystem::path& path, absl::string_view content);
// Decompresses a gzip file (fails the test on error).
std::string ReadGzipFile(const std::filesystem::path& path);

// Keeps the first `fraction` of the file's bytes (a truncated copy or download).
void TruncateFile(const std::filesystem::path& path, double fraction);

// Writes a short MPEG-4 test video (testsrc pattern) with the ffmpeg command-line tool.
// Returns false when ffmpeg is not installed; callers then GTEST_SKIP.
bool MakeTestVideo(const std::filesystem::path& path, int width, int height, int fps,
                   int frame_count);

// Number of valid gaze samples.
int CountValidGaze(const Recording& recording);
// The stream called `name`, or nullptr.
const ExtraStream* FindStream(const Recording& recording, absl::string_view name);

// The `line_number`-th line (1-based) of `text` replaced by `replacement`.
std::string ReplaceLine(absl::string_view text, int line_number, absl::string_view replacement);

}  // namespace a3d::testing

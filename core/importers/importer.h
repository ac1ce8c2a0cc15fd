#pragma once
// Importers: each reads one device's recording as its software writes it and returns the
// neutral Recording (core/capture/recording.h). Every importer:
//  - names the file, the line or record, and the field in every error;
//  - rejects non-monotonic timestamps within a stream, NaN/inf in a sample the device marks
//    valid, missing required columns/keys, truncated binary or compressed files;
//  - converts timestamps to int64 ns and gaze to pixels of the scene video image;
//  - returns a Recording that passes ValidateRecording().

#include <filesystem>
#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "core/capture/recording.h"

namespace a3d {

enum class TimestampUnit { kSeconds, kMilliseconds, kMicroseconds, kNanoseconds };

// Where normalised y = 0 lies. Pupil Core's norm_pos has y = 0 at the bottom; Tobii, Pupil
// Cloud and most CSV exports have it at the top.
enum class NormalizedYOrigin { kTop, kBottom };

struct ImportOptions {
  // Scene video to use instead of the one found beside the gaze data (or when none is).
  std::optional<std::filesystem::path> video_path;
  // Scene camera when the recording does not carry one (resolution is then also taken
  // from the video when one is readable).
  std::optional<Camera> scene_camera;
  // Generic tables: unit of the timestamp column and the y origin of normalised gaze.
  TimestampUnit timestamp_unit = TimestampUnit::kSeconds;
  bool timestamp_unit_set = false;  // false: importer default / detection
  NormalizedYOrigin y_origin = NormalizedYOrigin::kTop;
  // Samples below this confidence are imported as invalid (Pupil Core's own default: 0.6).
  double min_confidence = 0.6;
};

// One function per supported source. `path` is the folder (or file) as the device or its
// export tool wrote it.
absl::StatusOr<Recording> ImportNeonNative(const std::filesystem::path& dir, const ImportOptions& options);
absl::StatusOr<Recording> ImportPupilCloudCsv(const std::filesystem::path& dir, const ImportOptions& options);
absl::StatusOr<Recording> ImportPupilCoreExport(const std::filesystem::path& path, const ImportOptions& options);
absl::StatusOr<Recording> ImportTobiiGlasses2(const std::filesystem::path& path, const ImportOptions& options);
absl::StatusOr<Recording> ImportTobiiGlasses3(const std::filesystem::path& dir, const ImportOptions& options);
absl::StatusOr<Recording> ImportGenericGazeTable(const std::filesystem::path& file, const ImportOptions& options);

}  // namespace a3d

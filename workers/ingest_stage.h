#pragma once
// Stage "ingest": validates and indexes an uploaded scan folder (TUM or image-folder layout)
// or ETG recording folder (neutral, or any format core/importers reads). Writes
//   summary.json         the `a3d inspect --json` summary ("kind": "scan" | "recording"),
//                        with paths relative to the input folder and an "ingest" section
//   thumbnails/NNN.jpg   evenly spaced frames, scaled to thumbnail_width_px wide (recordings:
//                        decoded from the scene video with the gaze point drawn)
// and returns them as outputs "summary", "thumbnail_0", "thumbnail_1", ...
//
// Checks beyond the readers' own (which reject non-monotonic timestamps, NaN gaze marked
// valid, truncated files): every scan image decodes, with one size per stream; the scene
// video decodes to the end, with as many frames as the recording has frame timestamps;
// there is at least one valid gaze sample, and gaze and frames overlap in time.

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "workers/stage.h"

namespace a3d::workers {

struct IngestOptions {
  std::string kind = "auto";     // "auto", "scan" or "recording"
  std::string format = "auto";   // recording format (ImportRecording); "auto" detects
  int thumbnails = 4;
  int thumbnail_width_px = 320;
  bool decode_images = true;     // scans: decode every listed image, not only the first
  bool allow_missing_images = false;  // scans: accept image lists whose files are absent
  // Recordings: accept a video whose decoded frame count differs from the frame
  // timestamps by more than one (later stages pair frames and timestamps by index).
  bool allow_frame_count_mismatch = false;

  absl::Status Validate() const;
};

// From job parameters (keys as the field names); `subject_kind` ("scan", "recording" or
// empty) is the default kind. Unknown keys are InvalidArgument.
absl::StatusOr<IngestOptions> IngestOptionsFromParameters(const nlohmann::json& parameters,
                                                          std::string_view subject_kind);

absl::StatusOr<StageResult> RunIngest(const StageContext& context);

// The two halves, in ingest_scan.cc and ingest_recording.cc.
struct IngestIndex {
  nlohmann::json summary;
  std::vector<std::filesystem::path> thumbnails;  // relative to the output folder
  std::string headline;
};
absl::StatusOr<IngestIndex> IngestScan(const StageContext& context, const IngestOptions& options);
absl::StatusOr<IngestIndex> IngestRecording(const StageContext& context, const IngestOptions& options);

}  // namespace a3d::workers

#pragma once
// The neutral ETG recording format on disk (docs/formats.md, "Neutral ETG recording"):
//   recording.json          metadata, scene camera, file names   (format attention3d.recording v1)
//   gaze.csv                timestamp_ns,x_px,y_px,valid[,left_*...][,right_*...]
//   scene_timestamps.csv    frame_index,timestamp_ns
//   scene.<ext>             scene video, any codec FFmpeg decodes (optional)
//   events.csv              kind,start_ns,end_ns,label (optional)
//   streams/<name>.csv      timestamp_ns,<columns>     (optional, one per extra stream)

#include <filesystem>

#include "absl/status/statusor.h"
#include "core/capture/recording.h"

namespace a3d {

inline constexpr char kRecordingFormatName[] = "attention3d.recording";
inline constexpr int kRecordingFormatVersion = 1;

// True when `dir` holds a recording.json naming the neutral format.
bool IsNeutralRecording(const std::filesystem::path& dir);

// Reads and validates a neutral recording; scene_video.video_path becomes absolute.
absl::StatusOr<Recording> ReadNeutralRecording(const std::filesystem::path& dir);

struct WriteRecordingOptions {
  bool overwrite = false;   // replace an existing `dir`
  bool copy_video = true;   // copy the scene video into the recording (else keep its path)
};

// Writes into a temporary sibling directory and renames it to `dir` at the end, so a failure
// leaves no half-written recording. Validates first.
absl::Status WriteNeutralRecording(const Recording& recording, const std::filesystem::path& dir,
                                   const WriteRecordingOptions& options = {});

}  // namespace a3d

#pragma once
// The neutral ETG recording format on disk (docs/formats.md, "Neutral ETG recording"):
//   recording.json          metadata, scene camera, file names   (format attention3d.recording v1)
//   gaze.csv                timestamp_ns,x_px,y_px,valid[,left_*...][,right_*...]
//   scene_timestamps.csv    frame_index,timestamp_ns
//   scene.<ext>             scene video, any codec FFmpeg decodes (optional)
//   events.csv              kind,start_ns,end_ns,label (optional)
//   streams/<name>.csv      timestamp_ns,<columns>     (optional, one per extra stream)

#include <cstdint>
#include <filesystem>
#include <vector>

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

// The single files of the neutral format, exactly as WriteNeutralRecording writes them, for
// writers that assemble a recording folder piece by piece (the server's capture assembler).
// Each is written atomically; they do not validate (ReadNeutralRecording does, on read).
inline constexpr char kRecordingMetadataFileName[] = "recording.json";
inline constexpr char kGazeCsvFileName[] = "gaze.csv";
inline constexpr char kSceneTimestampsCsvFileName[] = "scene_timestamps.csv";
inline constexpr char kEventsCsvFileName[] = "events.csv";
absl::Status WriteGazeCsv(const std::vector<GazeSample>& gaze, const std::filesystem::path& path);
absl::Status WriteSceneTimestampsCsv(const std::vector<int64_t>& timestamps_ns,
                                     const std::filesystem::path& path);

}  // namespace a3d

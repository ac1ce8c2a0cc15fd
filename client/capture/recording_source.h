#pragma once
// Replays an ETG recording in any supported format (core/importers ImportRecording; the
// neutral format too) as capture messages. The recording is first written in the neutral
// format to a private temporary folder (without the video); its small files (recording.json,
// events.csv, streams/<name>.csv) are sent verbatim as CaptureFiles, so the server's folder
// matches what WriteNeutralRecording writes. Gaze goes as GazeBatch messages (one per
// `gaze_batch_ns` of samples), scene frame timestamps as SceneFrames batches, and the
// scene video file as VideoChunks of `video_chunk_bytes`, read from the original file and
// interleaved with the gaze by time (a chunk's time is the frame time of its last byte,
// assuming a constant bit rate).

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "client/capture/capture_source.h"
#include "core/importers/importer.h"

namespace a3d::client {

struct RecordingSourceOptions {
  std::string format = "auto";     // as `a3d import --format`
  ImportOptions import;
  int64_t gaze_batch_ns = 100'000'000;         // 100 ms of gaze per message
  int64_t video_chunk_bytes = int64_t{256} << 10;
  int scene_frames_per_batch = 30;

  absl::Status Validate() const;
};

absl::StatusOr<std::unique_ptr<CaptureSource>> OpenRecordingSource(const std::filesystem::path& path,
                                                                    const RecordingSourceOptions& options = {});

}  // namespace a3d::client

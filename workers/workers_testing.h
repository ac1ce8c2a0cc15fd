#pragma once
// Test support for the worker tests: tiny scans and recordings written in seconds.

#include <cstdint>
#include <filesystem>

namespace a3d::testing {

struct TinyRecordingOptions {
  int frames = 24;             // scene video frames at 12 fps, 160x120, MPEG-4 part 2
  int frame_timestamps = -1;   // -1: one per frame
  bool with_video = true;
  bool all_gaze_invalid = false;
};

// A neutral ETG recording in `dir` (created) with a generated scene video, gaze at 30 Hz
// moving across the image, and one frame timestamp per video frame.
void WriteTinyRecording(const std::filesystem::path& dir, const TinyRecordingOptions& options = {});

// A TUM-layout scan in `dir` (created): `frames` 80x60 colour and 16-bit depth PNGs with
// their lists, camera.json and a ground-truth trajectory.
void WriteTinyScan(const std::filesystem::path& dir, int frames = 8);

}  // namespace a3d::testing

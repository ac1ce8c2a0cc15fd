#pragma once
// Test inputs for the capture agent tests: a small TUM scan and a neutral recording written
// with seeded content, and helpers to turn a source into stored messages and back into a
// folder (compiled into capture_agent_test only).

#include <filesystem>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "attention3d/v1/capture.pb.h"
#include "client/capture/capture_source.h"
#include "core/capture/recording.h"

namespace a3d::testing {

namespace pb = ::attention3d::v1;

struct TestScanOptions {
  int frames = 8;
  bool with_hd = true;
  bool with_groundtruth = true;
  int64_t frame_interval_ns = 33'333'337;
};

// A TUM folder: rgb/<k>.png (8-bit colour), depth/<k>.png (16-bit), hd/<k>.jpg, rgb.txt,
// depth.txt, hd_rgb.txt, camera.json (with hd_camera), groundtruth.txt. Colour frame 2 has
// no depth within 20 ms (its depth image is missing) and one extra depth image at the end
// pairs with nothing, so colour-only and depth-only messages occur.
void WriteTestScan(const std::filesystem::path& dir, const TestScanOptions& options = {});

// A neutral recording: 1 s of 200 Hz gaze (some invalid, per-eye data on all), 30 fps
// scene frames, events, an "eda" stream and a 700 KiB scene.mp4 of seeded bytes (the
// recording readers do not decode the video).
void WriteTestRecording(const std::filesystem::path& dir);

// Every message of `source`, numbered 1, 2, 3, ...
std::vector<pb::CaptureRequest> DrainSource(client::CaptureSource& source);

// AssembleCapture over `messages`.
absl::Status AssembleMessages(const pb::CaptureOpen& open, const std::vector<pb::CaptureRequest>& messages,
                              const std::filesystem::path& out_dir);

std::string ReadBytes(const std::filesystem::path& path);

// Expects ReadScan of both folders to agree: timestamps of every stream, camera, depth
// scale, trajectory, and byte-identical images at each timestamp.
void ExpectSameScan(const std::filesystem::path& original, const std::filesystem::path& copy);

// Expects the recordings to agree: gaze (every field), frames, events, streams, metadata,
// scene camera and byte-identical video.
void ExpectSameRecording(const Recording& original, const Recording& copy);

}  // namespace a3d::testing

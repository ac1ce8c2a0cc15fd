#pragma once
// The server side of capture streaming (proto/attention3d/v1/capture.proto): checks each
// data message before it is stored, and on finish builds the capture folder from the
// stored messages. Pure: no gRPC server, no SQLite; the service layer owns the session
// directory and calls these. Folder layouts are in docs/capture.md.
//
//   SCAN       a TUM layout folder: rgb/<t>.png|jpg, depth/<t>.png, rgb.txt, depth.txt,
//              the HD image list (+ hd_rgb/<t>.<ext>) when camera.json declares an HD
//              camera, and every CaptureFile verbatim (camera.json, groundtruth.txt, ...).
//   RECORDING  a neutral recording folder: recording.json and every other CaptureFile
//              verbatim, gaze.csv from GazeBatch samples, scene_timestamps.csv from
//              SceneFrames, the scene video from contiguous VideoChunks.
//
// <t> is the timestamp in TUM's decimal seconds (core/scan/scan_text.h FormatNsAsSeconds).

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "attention3d/v1/capture.pb.h"

namespace a3d::server {

namespace pb = ::attention3d::v1;

struct CaptureLimits {
  // Largest serialized data message (ServiceOptions::max_chunk_bytes is the server's value).
  int64_t max_message_bytes = int64_t{4} << 20;
  // Longest CaptureFile path and video file name.
  int max_path_chars = 200;
};

// Checks the open message of a session: a known kind.
absl::Status ValidateCaptureOpen(const pb::CaptureOpen& open);

// Checks one data message before it is stored, so bad data is refused at once with a clear
// message: seq >= 1; a payload that belongs to the session's kind; sizes within `limits`;
// paths relative, without "..", of [A-Za-z0-9._-/] only, and not a file the assembler
// writes itself (rgb.txt, gaze.csv, ...); colour bytes matching their encoding; depth a
// 16-bit greyscale PNG; timestamps >= 0 and in order within the message; valid gaze finite.
// What needs several messages (order across messages, contiguous video) is checked by
// AssembleCapture.
absl::Status ValidateCaptureMessage(const pb::CaptureOpen& open, const pb::CaptureRequest& request,
                                    const CaptureLimits& limits = {});

// Returns the next stored data message of the session in seq order, nullopt at the end.
// A `finish` message also ends the stream.
using CaptureMessageSource =
    std::function<absl::StatusOr<std::optional<pb::CaptureRequest>>()>;

// Builds the capture folder at `out_dir` from the session's data messages, which must be
// seq 1, 2, 3, ... (each is checked with ValidateCaptureMessage again). Then reads the folder
// back with the core reader (ReadScan / ReadNeutralRecording), so an invalid capture is an
// error naming what is wrong. Writes into a hidden temporary sibling and renames it at the
// end: on error nothing is left at `out_dir`. An existing `out_dir` is AlreadyExists.
absl::Status AssembleCapture(const pb::CaptureOpen& open, const CaptureMessageSource& next_message,
                             const std::filesystem::path& out_dir,
                             const CaptureLimits& limits = {});

}  // namespace a3d::server

#pragma once
// Names shared by the capture checks and the assembler (internal to a3d_server_capture):
// which paths of a capture folder the server writes itself, and where streamed images go.

#include <cstdint>
#include <string>
#include <string_view>

#include "attention3d/v1/capture.pb.h"

namespace a3d::server {

// Folders of the streamed images in an assembled scan ("rgb", "depth", "hd_rgb").
inline constexpr std::string_view kRgbDir = "rgb";
inline constexpr std::string_view kDepthDir = "depth";
inline constexpr std::string_view kHdRgbDir = "hd_rgb";

// True for paths the assembler writes from the streamed data, which a CaptureFile may not
// take: SCAN rgb.txt, depth.txt, hd_rgb.txt and anything under rgb/, depth/, hd_rgb/;
// RECORDING gaze.csv, scene_timestamps.csv.
bool IsGeneratedPath(::attention3d::v1::CaptureKind kind, std::string_view path);
// The same as text for messages ("rgb.txt, depth.txt, ...").
std::string_view GeneratedPathsDescription(::attention3d::v1::CaptureKind kind);

// "file", "rgbd", "gaze", "video", "scene_frames", "open", "finish", "no payload".
std::string_view PayloadName(::attention3d::v1::CaptureRequest::PayloadCase payload);
// "scan", "recording", "unspecified".
std::string_view CaptureKindName(::attention3d::v1::CaptureKind kind);

// "<dir>/<TUM seconds>.<png|jpg>" for an image of `encoding` ("png" or "jpeg").
std::string StreamedImagePath(std::string_view dir, int64_t timestamp_ns, std::string_view encoding);

}  // namespace a3d::server

#include "server/capture/capture_layout.h"

#include "absl/strings/str_cat.h"
#include "core/capture/recording_io.h"
#include "core/scan/scan_text.h"
#include "core/scan/tum_format.h"
#include "core/util/status.h"

namespace a3d::server {
namespace pb = ::attention3d::v1;
namespace {

bool IsUnder(std::string_view path, std::string_view dir) {
  return path.size() > dir.size() && path.substr(0, dir.size()) == dir && path[dir.size()] == '/';
}

}  // namespace

bool IsGeneratedPath(pb::CaptureKind kind, std::string_view path) {
  if (kind == pb::CAPTURE_KIND_SCAN) {
    return path == kTumRgbListName || path == kTumDepthListName || path == "hd_rgb.txt" ||
           path == kRgbDir || path == kDepthDir || path == kHdRgbDir || IsUnder(path, kRgbDir) ||
           IsUnder(path, kDepthDir) || IsUnder(path, kHdRgbDir);
  }
  return path == kGazeCsvFileName || path == kSceneTimestampsCsvFileName;
}

std::string_view GeneratedPathsDescription(pb::CaptureKind kind) {
  return kind == pb::CAPTURE_KIND_SCAN ? "rgb.txt, depth.txt, hd_rgb.txt, rgb/, depth/, hd_rgb/"
                                       : "gaze.csv, scene_timestamps.csv";
}

std::string_view PayloadName(pb::CaptureRequest::PayloadCase payload) {
  switch (payload) {
    case pb::CaptureRequest::kOpen: return "open";
    case pb::CaptureRequest::kFile: return "file";
    case pb::CaptureRequest::kRgbd: return "rgbd";
    case pb::CaptureRequest::kGaze: return "gaze";
    case pb::CaptureRequest::kVideo: return "video";
    case pb::CaptureRequest::kSceneFrames: return "scene_frames";
    case pb::CaptureRequest::kFinish: return "finish";
    default: return "no payload";
  }
}

std::string_view CaptureKindName(pb::CaptureKind kind) {
  switch (kind) {
    case pb::CAPTURE_KIND_SCAN: return "scan";
    case pb::CAPTURE_KIND_RECORDING: return "recording";
    default: return "unspecified";
  }
}

std::string StreamedImagePath(std::string_view dir, int64_t timestamp_ns, std::string_view encoding) {
  return absl::StrCat(ToAbsl(dir), "/", FormatNsAsSeconds(timestamp_ns), encoding == "jpeg" ? ".jpg" : ".png");
}

}  // namespace a3d::server

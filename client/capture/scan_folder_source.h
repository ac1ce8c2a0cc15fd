#pragma once
// Replays a scan folder (core/scan ReadScan: TUM layout, or image folders) as capture
// messages: camera.json and groundtruth.txt first as CaptureFiles (verbatim for the TUM
// layout; written from what was read for image folders, so the server's TUM folder has the
// same intrinsics, depth scale and poses), then the images in time order with their file
// bytes unchanged. Each colour image travels with the depth image associated to it (the
// first colour image to claim a depth image takes it); unpaired images travel alone; HD
// colour images as hd frames. Images are read from disk only when their message is due.

#include <filesystem>
#include <memory>

#include "absl/status/statusor.h"
#include "client/capture/capture_source.h"

namespace a3d::client {

absl::StatusOr<std::unique_ptr<CaptureSource>> OpenScanFolderSource(const std::filesystem::path& dir);

}  // namespace a3d::client

#pragma once
// Reads a scan folder of either supported layout (docs/formats_scan.md):
//   tum            rgb.txt + depth.txt (+ groundtruth.txt, camera.json, hd_rgb.txt)
//   image_folders  depth/ plus image/, color/ or rgb/ (+ trajectory.log or pose.txt)

#include <cstdint>
#include <filesystem>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/scan/scan.h"

namespace a3d {

struct ScanReadOptions {
  // Colour and depth images pair when their timestamps differ by at most this (TUM: 20 ms).
  int64_t max_association_difference_ns = 20'000'000;
  // Count which listed image files exist (RgbdScan::image_files).
  bool check_image_files = true;
  // With check_image_files: fail with NotFound when any listed image is missing. Set it to
  // false to read lists that ship without images and report the counts instead.
  bool require_image_files = true;

  absl::Status Validate() const;
};

// Which layout `dir` holds; NotFound naming what was looked for when it is neither.
absl::StatusOr<ScanLayout> DetectScanLayout(const std::filesystem::path& dir);

absl::StatusOr<RgbdScan> ReadScan(const std::filesystem::path& dir,
                                  const ScanReadOptions& options = {});

// Counts listed colour, depth and HD images present under scan.root.
ImageFileCheck CheckImageFiles(const RgbdScan& scan);

}  // namespace a3d

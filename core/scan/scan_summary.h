#pragma once
// What `a3d inspect` says about a scan: counts, rates, gaps, missing files, image format,
// depth range, intrinsics and trajectory. SummarizeScan reads at most one colour and one
// depth image (the first present), so it is fast on any scan size.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "core/camera/camera.h"
#include "core/geometry/rigid3.h"
#include "core/scan/scan.h"
#include "core/util/timing_stats.h"

namespace a3d {

// kGapFactor (core/util/timing_stats.h): an interval longer than 2.5 median intervals is a gap.

struct StreamSummary {
  int64_t count = 0;
  double rate_hz = 0;        // 1 / median interval; 0 with fewer than 2 samples
  double duration_s = 0;     // last - first timestamp
  int64_t gap_count = 0;     // intervals > kGapFactor x median
  double longest_gap_s = 0;  // the longest such interval; 0 when there is none
};

// `timestamps_ns` sorted ascending.
StreamSummary SummarizeTimestamps(const std::vector<int64_t>& timestamps_ns);

struct ImageInfo {
  std::string path;  // relative to the scan root
  int width = 0;
  int height = 0;
  int channels = 0;
  int bits_per_channel = 0;  // 8, 16 or 32
};

// The size and format of an encoded image (PNG, JPEG, any format OpenCV decodes) held in
// memory, e.g. an uploaded ROI reference image; DataLoss naming `name` when the bytes are not
// a decodable image.
absl::StatusOr<ImageInfo> ProbeEncodedImage(std::string_view bytes, const std::string& name);

// Over the valid (non-zero) pixels of one depth image, in metres.
struct DepthRange {
  std::string path;
  double min_m = 0;
  double median_m = 0;
  double max_m = 0;
  double invalid_fraction = 0;  // pixels with value 0 (no measurement)
};

struct HdSummary {
  Camera camera;
  Rigid3d rgb_from_hd;
  double baseline_m = 0;  // distance between the HD and RGB-D colour camera centres
  std::string image_list;
  StreamSummary images;
};

struct ScanSummary {
  std::string root;
  ScanLayout layout = ScanLayout::kTum;
  StreamSummary rgb;
  StreamSummary depth;
  bool timestamps_synthesized = false;
  int64_t frame_count = 0;      // associated colour-depth pairs
  int64_t unmatched_rgb = 0;    // colour images without depth within tolerance
  int64_t unmatched_depth = 0;  // depth images no frame uses
  double max_association_difference_s = 0;
  double max_abs_depth_offset_s = 0;  // over associated frames
  ImageFileCheck image_files;
  std::optional<ImageInfo> rgb_image;    // first present colour image
  std::optional<ImageInfo> depth_image;  // first present depth image
  std::optional<DepthRange> depth_range;
  Camera camera;
  double depth_scale = 0;
  std::string intrinsics_source;
  bool intrinsics_defaulted = false;
  std::string trajectory_source;  // empty when there is no trajectory
  StreamSummary trajectory;       // count = number of poses
  double path_length_m = 0;       // sum of distances between consecutive camera centres
  std::optional<HdSummary> hd;
  // Things a person should look at: defaulted intrinsics, missing files, size mismatches.
  std::vector<std::string> warnings;
};

// Fails (InvalidArgument naming the file) when the first present depth image is not 16-bit
// single-channel, or (DataLoss) when an image cannot be decoded.
absl::StatusOr<ScanSummary> SummarizeScan(const RgbdScan& scan);

nlohmann::json ScanSummaryToJson(const ScanSummary& summary);

// A few aligned lines, e.g.
//   colour        798 listed, 0 present; 31.15 Hz over 26.57 s, no gaps
std::string FormatScanSummaryText(const ScanSummary& summary);

}  // namespace a3d

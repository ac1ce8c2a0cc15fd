#include "core/scan/scan_summary.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <system_error>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "core/scan/association.h"
#include "core/scan/camera_json.h"
#include "core/util/status.h"

namespace a3d {
namespace fs = std::filesystem;
namespace {

constexpr double kNsPerSecond = 1e9;

std::vector<int64_t> TimestampsOf(const std::vector<TimedFile>& files) {
  std::vector<int64_t> timestamps_ns;
  for (const TimedFile& file : files) timestamps_ns.push_back(file.timestamp_ns);
  return timestamps_ns;
}

std::vector<int64_t> TimestampsOf(const std::vector<TimedPose>& poses) {
  std::vector<int64_t> timestamps_ns;
  for (const TimedPose& pose : poses) timestamps_ns.push_back(pose.timestamp_ns);
  return timestamps_ns;
}

// Relative path of the first listed file that exists; skips the search when a file check
// already found none (798 failed stats are cheap, but pointless).
std::optional<std::string> FirstPresent(const fs::path& root, const std::vector<TimedFile>& files,
                                        const ImageFileCount& count, bool checked) {
  if (checked && count.present == 0) return std::nullopt;
  for (const TimedFile& file : files) {
    std::error_code error;
    if (fs::is_regular_file(root / file.path, error)) return file.path;
  }
  return std::nullopt;
}

// The OpenCV boundary: decoding errors and exceptions become a Status naming the file.
absl::StatusOr<cv::Mat> ReadImageUnchanged(const fs::path& path) {
  cv::Mat image;
  try {
    image = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return absl::DataLossError(absl::StrCat(path.string(), ": cannot decode image: ", e.what()));
  }
  if (image.empty()) {
    return absl::DataLossError(absl::StrCat(path.string(), ": cannot decode image"));
  }
  return image;
}

ImageInfo InfoOf(const std::string& path, const cv::Mat& image) {
  return ImageInfo{path, image.cols, image.rows, image.channels(),
                   static_cast<int>(image.elemSize1() * 8)};
}

}  // namespace

absl::StatusOr<ImageInfo> ProbeEncodedImage(std::string_view bytes, const std::string& name) {
  if (bytes.empty()) return absl::DataLossError(absl::StrCat(name, ": cannot decode image: the file is empty"));
  if (bytes.size() > static_cast<size_t>(std::numeric_limits<int>::max())) {
    return absl::DataLossError(absl::StrCat(name, ": cannot decode image: larger than 2 GiB"));
  }
  cv::Mat image;
  try {
    const cv::Mat buffer(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
    image = cv::imdecode(buffer, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return absl::DataLossError(absl::StrCat(name, ": cannot decode image: ", e.what()));
  }
  if (image.empty()) return absl::DataLossError(absl::StrCat(name, ": cannot decode image (not a PNG, JPEG or other image format)"));
  return InfoOf(name, image);
}

namespace {

DepthRange ComputeDepthRange(const std::string& path, const cv::Mat& depth, double depth_scale) {
  std::vector<uint16_t> valid;
  valid.reserve(depth.total());
  for (int row = 0; row < depth.rows; ++row) {
    const uint16_t* pixels = depth.ptr<uint16_t>(row);
    for (int col = 0; col < depth.cols; ++col) {
      if (pixels[col] != 0) valid.push_back(pixels[col]);
    }
  }
  DepthRange range;
  range.path = path;
  range.invalid_fraction = 1.0 - static_cast<double>(valid.size()) / depth.total();
  if (valid.empty()) return range;
  const auto [min_it, max_it] = std::minmax_element(valid.begin(), valid.end());
  range.min_m = *min_it / depth_scale;
  range.max_m = *max_it / depth_scale;
  std::nth_element(valid.begin(), valid.begin() + valid.size() / 2, valid.end());
  range.median_m = valid[valid.size() / 2] / depth_scale;
  return range;
}

absl::Status SummarizeColourImage(const RgbdScan& scan, ScanSummary* summary) {
  const std::optional<std::string> path =
      FirstPresent(scan.root, scan.rgb, scan.image_files.rgb, scan.image_files.checked);
  if (!path) return absl::OkStatus();
  A3D_ASSIGN_OR_RETURN(const cv::Mat image, ReadImageUnchanged(scan.root / *path));
  summary->rgb_image = InfoOf(*path, image);
  return absl::OkStatus();
}

absl::Status SummarizeDepthImage(const RgbdScan& scan, ScanSummary* summary) {
  const std::optional<std::string> path =
      FirstPresent(scan.root, scan.depth, scan.image_files.depth, scan.image_files.checked);
  if (!path) return absl::OkStatus();
  A3D_ASSIGN_OR_RETURN(const cv::Mat image, ReadImageUnchanged(scan.root / *path));
  if (image.type() != CV_16UC1) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: depth image must be 16-bit single-channel, found %d-bit %d-channel",
        (scan.root / *path).string(), static_cast<int>(image.elemSize1() * 8), image.channels()));
  }
  summary->depth_image = InfoOf(*path, image);
  summary->depth_range = ComputeDepthRange(*path, image, scan.depth_scale);
  return absl::OkStatus();
}

void SummarizeFrames(const RgbdScan& scan, ScanSummary* summary) {
  summary->frame_count = static_cast<int64_t>(scan.frames.size());
  summary->unmatched_rgb = static_cast<int64_t>(scan.rgb.size() - scan.frames.size());
  summary->unmatched_depth = CountUnusedDepth(scan.frames, scan.depth.size());
  summary->max_association_difference_s = scan.max_association_difference_ns / kNsPerSecond;
  for (const RgbdFrame& frame : scan.frames) {
    summary->max_abs_depth_offset_s =
        std::max(summary->max_abs_depth_offset_s, std::llabs(frame.depth_offset_ns) / kNsPerSecond);
  }
}

void SummarizeTrajectory(const RgbdScan& scan, ScanSummary* summary) {
  summary->trajectory_source = scan.trajectory_source;
  summary->trajectory = SummarizeTimestamps(TimestampsOf(scan.trajectory));
  for (size_t i = 1; i < scan.trajectory.size(); ++i) {
    summary->path_length_m += TranslationDistance(scan.trajectory[i - 1].world_from_camera,
                                                  scan.trajectory[i].world_from_camera);
  }
}

void AddFileWarning(std::string_view what, const ImageFileCount& count, ScanSummary* summary) {
  if (count.present == count.listed) return;
  summary->warnings.push_back(
      absl::StrCat(count.listed, " ", ToAbsl(what), " files listed, ", count.present, " present"));
}

void AddSizeWarning(std::string_view what, const std::optional<ImageInfo>& image,
                    const Camera& camera, ScanSummary* summary) {
  if (!image || (image->width == camera.width && image->height == camera.height)) return;
  summary->warnings.push_back(
      absl::StrCat(ToAbsl(what), " image ", image->path, " is ", image->width, "x", image->height,
                   " but the intrinsics are for ", camera.width, "x", camera.height));
}

void AddWarnings(const RgbdScan& scan, ScanSummary* summary) {
  if (scan.intrinsics_defaulted) {
    summary->warnings.push_back(
        absl::StrCat("no camera.json: intrinsics are the ", scan.intrinsics_source));
  }
  if (scan.timestamps_synthesized) {
    summary->warnings.push_back("no timestamps in this layout: synthesised at 30 Hz");
  }
  if (scan.image_files.checked) {
    AddFileWarning("colour", scan.image_files.rgb, summary);
    AddFileWarning("depth", scan.image_files.depth, summary);
    AddFileWarning("HD colour", scan.image_files.hd, summary);
  }
  AddSizeWarning("colour", summary->rgb_image, scan.camera, summary);
  AddSizeWarning("depth", summary->depth_image, scan.camera, summary);
  if (scan.layout == ScanLayout::kImageFolders && !scan.trajectory.empty() &&
      scan.trajectory.size() != scan.frames.size()) {
    summary->warnings.push_back(absl::StrCat(scan.trajectory_source, " has ",
                                             scan.trajectory.size(), " poses for ",
                                             scan.frames.size(), " frames"));
  }
}

nlohmann::json StreamToJson(const StreamSummary& stream) {
  return {{"count", stream.count},
          {"rate_hz", stream.rate_hz},
          {"duration_s", stream.duration_s},
          {"gap_count", stream.gap_count},
          {"longest_gap_s", stream.longest_gap_s}};
}

nlohmann::json FilesToJson(bool checked, const ImageFileCount& count) {
  if (!checked) return nullptr;
  return {
      {"listed", count.listed}, {"present", count.present}, {"first_missing", count.first_missing}};
}

nlohmann::json ImageToJson(const std::optional<ImageInfo>& image) {
  if (!image) return nullptr;
  return {{"path", image->path},
          {"width", image->width},
          {"height", image->height},
          {"channels", image->channels},
          {"bits_per_channel", image->bits_per_channel}};
}

nlohmann::json DepthRangeToJson(const std::optional<DepthRange>& range) {
  if (!range) return nullptr;
  return {{"path", range->path},
          {"min_m", range->min_m},
          {"median_m", range->median_m},
          {"max_m", range->max_m},
          {"invalid_fraction", range->invalid_fraction}};
}

nlohmann::json HdToJson(const std::optional<HdSummary>& hd, const ImageFileCheck& files) {
  if (!hd) return nullptr;
  const Eigen::Quaterniond& q = hd->rgb_from_hd.rotation;
  const Eigen::Vector3d& t = hd->rgb_from_hd.translation;
  return {{"camera", nlohmann::json(CameraToJson(hd->camera))},
          {"rgb_from_hd",
           {{"quaternion_xyzw", {q.x(), q.y(), q.z(), q.w()}},
            {"translation_m", {t.x(), t.y(), t.z()}}}},
          {"baseline_m", hd->baseline_m},
          {"image_list", hd->image_list},
          {"images", StreamToJson(hd->images)},
          {"files", FilesToJson(files.checked, files.hd)}};
}

// "798 listed, 0 present; 31.15 Hz over 26.57 s, no gaps"
std::string FormatStream(const StreamSummary& stream, bool checked, const ImageFileCount& count) {
  std::string text = absl::StrCat(stream.count, " listed");
  if (checked) absl::StrAppend(&text, ", ", count.present, " present");
  absl::StrAppend(&text,
                  absl::StrFormat("; %.2f Hz over %.2f s, ", stream.rate_hz, stream.duration_s));
  if (stream.gap_count == 0) return text + "no gaps";
  return text + absl::StrFormat("%d gap%s (longest %.3f s)", stream.gap_count,
                                stream.gap_count == 1 ? "" : "s", stream.longest_gap_s);
}

std::string FormatCamera(const Camera& camera) {
  std::string text =
      absl::StrFormat("%s %dx%d fx=%g fy=%g cx=%g cy=%g", CameraModelName(camera.model),
                      camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy);
  if (!camera.distortion.empty()) {
    absl::StrAppend(&text, " distortion [", absl::StrJoin(camera.distortion, ", "), "]");
  }
  return text;
}

std::string FormatImages(const ScanSummary& summary) {
  const auto describe = [](const std::optional<ImageInfo>& image) {
    if (!image) return std::string("not read (no file present)");
    return absl::StrFormat("%dx%d %d-bit x%d", image->width, image->height, image->bits_per_channel,
                           image->channels);
  };
  return absl::StrCat("colour ", describe(summary.rgb_image), ", depth ",
                      describe(summary.depth_image));
}

std::string FormatFrames(const ScanSummary& summary) {
  if (summary.timestamps_synthesized) {
    return absl::StrFormat("%d paired by file stem; unmatched: %d colour, %d depth",
                           summary.frame_count, summary.unmatched_rgb, summary.unmatched_depth);
  }
  return absl::StrFormat(
      "%d associated (|offset| <= %.1f ms, max %.1f ms); unmatched: %d "
      "colour, %d depth",
      summary.frame_count, summary.max_association_difference_s * 1e3,
      summary.max_abs_depth_offset_s * 1e3, summary.unmatched_rgb, summary.unmatched_depth);
}

std::string FormatTrajectory(const ScanSummary& summary) {
  if (summary.trajectory_source.empty()) return "none";
  const StreamSummary& poses = summary.trajectory;
  std::string text = absl::StrFormat("%s: %d poses; %.2f Hz over %.2f s", summary.trajectory_source,
                                     poses.count, poses.rate_hz, poses.duration_s);
  if (poses.gap_count > 0) {
    absl::StrAppend(&text, absl::StrFormat(", %d gap%s (longest %.3f s)", poses.gap_count,
                                           poses.gap_count == 1 ? "" : "s", poses.longest_gap_s));
  }
  return text + absl::StrFormat("; path %.2f m", summary.path_length_m);
}

std::string FormatHd(const ScanSummary& summary) {
  if (!summary.hd) return "none";
  const HdSummary& hd = *summary.hd;
  std::string text =
      absl::StrFormat("%s; %.1f mm from the colour camera; %s: ", FormatCamera(hd.camera),
                      hd.baseline_m * 1e3, hd.image_list);
  return text + FormatStream(hd.images, summary.image_files.checked, summary.image_files.hd);
}

void AppendLine(std::string_view label, std::string_view value, std::string* text) {
  absl::StrAppend(text, absl::StrFormat("%-13s %s\n", label, value));
}

}  // namespace

StreamSummary SummarizeTimestamps(const std::vector<int64_t>& timestamps_ns) {
  // The statistics themselves are the ones every stream gets (core/util/timing_stats.h).
  const TimingStats stats = ComputeTimingStats(timestamps_ns);
  StreamSummary summary;
  summary.count = stats.count;
  summary.rate_hz = stats.rate_hz;
  summary.duration_s = stats.duration_s;
  summary.gap_count = stats.gaps;
  summary.longest_gap_s = stats.gaps > 0 ? stats.longest_gap_s : 0.0;
  return summary;
}

absl::StatusOr<ScanSummary> SummarizeScan(const RgbdScan& scan) {
  ScanSummary summary;
  summary.root = scan.root.string();
  summary.layout = scan.layout;
  summary.rgb = SummarizeTimestamps(TimestampsOf(scan.rgb));
  summary.depth = SummarizeTimestamps(TimestampsOf(scan.depth));
  summary.timestamps_synthesized = scan.timestamps_synthesized;
  summary.image_files = scan.image_files;
  summary.camera = scan.camera;
  summary.depth_scale = scan.depth_scale;
  summary.intrinsics_source = scan.intrinsics_source;
  summary.intrinsics_defaulted = scan.intrinsics_defaulted;
  SummarizeFrames(scan, &summary);
  SummarizeTrajectory(scan, &summary);
  A3D_RETURN_IF_ERROR(SummarizeColourImage(scan, &summary));
  A3D_RETURN_IF_ERROR(SummarizeDepthImage(scan, &summary));
  if (scan.hd) {
    summary.hd =
        HdSummary{scan.hd->camera, scan.hd->rgb_from_hd, scan.hd->rgb_from_hd.translation.norm(),
                  scan.hd->image_list, SummarizeTimestamps(TimestampsOf(scan.hd->images))};
  }
  AddWarnings(scan, &summary);
  return summary;
}

nlohmann::json ScanSummaryToJson(const ScanSummary& summary) {
  const ImageFileCheck& files = summary.image_files;
  nlohmann::json json;
  json["kind"] = "scan";
  json["root"] = summary.root;
  json["layout"] = std::string(ScanLayoutName(summary.layout));
  json["colour"] = StreamToJson(summary.rgb);
  json["colour"]["files"] = FilesToJson(files.checked, files.rgb);
  json["depth"] = StreamToJson(summary.depth);
  json["depth"]["files"] = FilesToJson(files.checked, files.depth);
  json["timestamps_synthesized"] = summary.timestamps_synthesized;
  json["frames"] = {{"associated", summary.frame_count},
                    {"unmatched_colour", summary.unmatched_rgb},
                    {"unmatched_depth", summary.unmatched_depth},
                    {"max_difference_s", summary.max_association_difference_s},
                    {"max_abs_depth_offset_s", summary.max_abs_depth_offset_s}};
  json["images"] = {{"colour", ImageToJson(summary.rgb_image)},
                    {"depth", ImageToJson(summary.depth_image)}};
  json["depth_range"] = DepthRangeToJson(summary.depth_range);
  json["intrinsics"] = nlohmann::json(CameraToJson(summary.camera));
  json["intrinsics"]["depth_scale"] = summary.depth_scale;
  json["intrinsics"]["source"] = summary.intrinsics_source;
  json["intrinsics"]["defaulted"] = summary.intrinsics_defaulted;
  json["trajectory"] = nullptr;
  if (!summary.trajectory_source.empty()) {
    json["trajectory"] = StreamToJson(summary.trajectory);
    json["trajectory"]["source"] = summary.trajectory_source;
    json["trajectory"]["path_length_m"] = summary.path_length_m;
  }
  json["hd"] = HdToJson(summary.hd, files);
  json["warnings"] = summary.warnings;
  return json;
}

std::string FormatScanSummaryText(const ScanSummary& summary) {
  const ImageFileCheck& files = summary.image_files;
  std::string text;
  AppendLine("layout", absl::StrCat(ToAbsl(ScanLayoutName(summary.layout)), "  ", summary.root),
             &text);
  AppendLine("colour", FormatStream(summary.rgb, files.checked, files.rgb), &text);
  AppendLine("depth", FormatStream(summary.depth, files.checked, files.depth), &text);
  AppendLine("frames", FormatFrames(summary), &text);
  AppendLine("camera",
             absl::StrCat(FormatCamera(summary.camera), " [", summary.intrinsics_source, "]"),
             &text);
  AppendLine("depth scale", absl::StrCat(summary.depth_scale, " units/m"), &text);
  AppendLine("images", FormatImages(summary), &text);
  if (const std::optional<DepthRange>& range = summary.depth_range) {
    AppendLine(
        "depth range",
        absl::StrFormat("%.3f / %.3f / %.3f m (min / median / max), %.1f%% invalid", range->min_m,
                        range->median_m, range->max_m, range->invalid_fraction * 100),
        &text);
  }
  AppendLine("trajectory", FormatTrajectory(summary), &text);
  AppendLine("hd camera", FormatHd(summary), &text);
  for (const std::string& warning : summary.warnings) AppendLine("warning", warning, &text);
  return text;
}

}  // namespace a3d

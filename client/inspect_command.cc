#include "client/inspect_command.h"

#include "absl/strings/str_cat.h"
#include "core/capture/recording_summary.h"
#include "core/capture/video_probe.h"
#include "core/importers/detect.h"
#include "core/scan/scan_reader.h"
#include "core/scan/scan_summary.h"
#include "core/util/status.h"

namespace a3d::cli {
namespace fs = std::filesystem;

namespace {

// A recording format is more specific than a scan layout (image folders match loosely),
// so recordings are tried first.
absl::StatusOr<bool> IsScan(const InspectOptions& options) {
  if (options.format == "scan") return true;
  if (options.format != "auto") return false;
  if (DetectRecordingFormat(options.path).ok()) return false;
  if (fs::is_directory(options.path) && DetectScanLayout(options.path).ok()) return true;
  return DetectRecordingFormat(options.path).status();  // the message lists what was looked for
}

absl::StatusOr<std::string> InspectScan(const InspectOptions& options) {
  ScanReadOptions read_options;
  read_options.require_image_files = false;  // report missing images instead of refusing
  A3D_ASSIGN_OR_RETURN(RgbdScan scan, ReadScan(options.path, read_options));
  A3D_ASSIGN_OR_RETURN(ScanSummary summary, SummarizeScan(scan));
  if (options.json) return ScanSummaryToJson(summary).dump(2) + "\n";
  return FormatScanSummaryText(summary);
}

absl::StatusOr<std::string> InspectRecording(const InspectOptions& options) {
  ImportOptions import_options;
  import_options.video_path = options.video_path;
  A3D_ASSIGN_OR_RETURN(Recording recording, ImportRecording(options.path, options.format, import_options));
  std::optional<VideoInfo> video;
  if (!recording.scene_video.video_path.empty()) {
    A3D_ASSIGN_OR_RETURN(video, ProbeVideo(recording.scene_video.video_path,
                                           {.decode_all_frames = options.decode_video}));
  }
  const RecordingSummary summary = SummarizeRecording(recording, video);
  if (options.json) {
    nlohmann::json j = RecordingSummaryToJson(summary);
    j["path"] = options.path.string();
    return j.dump(2) + "\n";
  }
  return absl::StrCat(options.path.string(), "\n", FormatRecordingSummaryText(summary));
}

}  // namespace

absl::StatusOr<std::string> RunInspect(const InspectOptions& options) {
  A3D_ASSIGN_OR_RETURN(bool is_scan, IsScan(options));
  return is_scan ? InspectScan(options) : InspectRecording(options);
}

}  // namespace a3d::cli

#include "workers/ingest_stage.h"

#include "absl/strings/str_cat.h"
#include "core/importers/detect.h"
#include "core/scan/scan_reader.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d::workers {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

// As `a3d inspect`: a recording format is more specific than a scan layout (image folders
// match loosely), so recordings are tried first.
absl::StatusOr<std::string> DetectKind(const fs::path& dir) {
  const absl::StatusOr<std::string> format = DetectRecordingFormat(dir);
  if (format.ok()) return std::string("recording");
  const absl::StatusOr<ScanLayout> layout = DetectScanLayout(dir);
  if (layout.ok()) return std::string("scan");
  return absl::InvalidArgumentError(absl::StrCat("the upload is neither an ETG recording (",
                                                 ToAbsl(std::string(format.status().message())),
                                                 ") nor a scan (", ToAbsl(std::string(layout.status().message())),
                                                 ")"));
}

}  // namespace

absl::Status IngestOptions::Validate() const {
  if (kind != "auto" && kind != "scan" && kind != "recording") {
    return absl::InvalidArgumentError(absl::StrCat("parameter 'kind' must be auto, scan or recording, got '", kind, "'"));
  }
  if (thumbnails < 0 || thumbnails > 100) {
    return absl::InvalidArgumentError(absl::StrCat("parameter 'thumbnails' must be in [0, 100], got ", thumbnails));
  }
  if (thumbnail_width_px < 16 || thumbnail_width_px > 4096) {
    return absl::InvalidArgumentError(
        absl::StrCat("parameter 'thumbnail_width_px' must be in [16, 4096], got ", thumbnail_width_px));
  }
  return absl::OkStatus();
}

absl::StatusOr<IngestOptions> IngestOptionsFromParameters(const json& parameters, std::string_view subject_kind) {
  A3D_RETURN_IF_ERROR(CheckParameterKeys(parameters, {"kind", "format", "thumbnails", "thumbnail_width_px",
                                                      "decode_images", "allow_missing_images",
                                                      "allow_frame_count_mismatch"}));
  IngestOptions options;
  if (subject_kind == "scan" || subject_kind == "recording") options.kind = std::string(subject_kind);
  A3D_ASSIGN_OR_RETURN(options.kind, StringParameter(parameters, "kind", options.kind));
  A3D_ASSIGN_OR_RETURN(options.format, StringParameter(parameters, "format", options.format));
  A3D_ASSIGN_OR_RETURN(const int64_t thumbnails, IntParameter(parameters, "thumbnails", options.thumbnails));
  A3D_ASSIGN_OR_RETURN(const int64_t width, IntParameter(parameters, "thumbnail_width_px", options.thumbnail_width_px));
  options.thumbnails = static_cast<int>(std::clamp<int64_t>(thumbnails, -1, 1000));
  options.thumbnail_width_px = static_cast<int>(std::clamp<int64_t>(width, -1, 100000));
  A3D_ASSIGN_OR_RETURN(options.decode_images, BoolParameter(parameters, "decode_images", options.decode_images));
  A3D_ASSIGN_OR_RETURN(options.allow_missing_images,
                       BoolParameter(parameters, "allow_missing_images", options.allow_missing_images));
  A3D_ASSIGN_OR_RETURN(options.allow_frame_count_mismatch,
                       BoolParameter(parameters, "allow_frame_count_mismatch", options.allow_frame_count_mismatch));
  if (options.format != "auto" && options.kind == "auto") options.kind = "recording";
  A3D_RETURN_IF_ERROR(options.Validate());
  return options;
}

absl::StatusOr<StageResult> RunIngest(const StageContext& context) {
  A3D_ASSIGN_OR_RETURN(IngestOptions options, IngestOptionsFromParameters(context.parameters, context.subject_kind));
  if (options.kind == "auto") {
    A3D_ASSIGN_OR_RETURN(options.kind, DetectKind(context.input_dir));
  }
  context.progress.Report(0.0, absl::StrCat("reading the ", options.kind));
  A3D_ASSIGN_OR_RETURN(IngestIndex index, options.kind == "scan" ? IngestScan(context, options)
                                                                 : IngestRecording(context, options));
  index.summary["ingest"]["thumbnails"] = json::array();
  for (const fs::path& thumbnail : index.thumbnails) {
    index.summary["ingest"]["thumbnails"].push_back(thumbnail.generic_string());
  }
  A3D_RETURN_IF_ERROR(WriteFileAtomically(context.output_dir / "summary.json", index.summary.dump(2) + "\n"));
  StageResult result;
  result.outputs.emplace_back("summary", "summary.json");
  for (size_t i = 0; i < index.thumbnails.size(); ++i) {
    result.outputs.emplace_back(absl::StrCat("thumbnail_", i), index.thumbnails[i]);
  }
  result.summary = std::move(index.summary);
  result.headline = std::move(index.headline);
  return result;
}

}  // namespace a3d::workers

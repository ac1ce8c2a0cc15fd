#include "workers/detect_rois_stage.h"

#include <algorithm>
#include <chrono>
#include <map>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/roi/roi_definitions.h"
#include "core/scan/scan_reader.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d::workers {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {


struct VideoFrames {
  std::string source;  // "hd_rgb" or "rgb"
  std::vector<TimedFile> frames;
};

VideoFrames FramesOf(const RgbdScan& scan) {
  if (scan.hd && !scan.hd->images.empty()) return {"hd_rgb", scan.hd->images};
  return {"rgb", scan.rgb};
}

std::string PolygonText(const std::vector<Eigen::Vector2d>& polygon) {
  std::string out;
  for (const Eigen::Vector2d& p : polygon) absl::StrAppend(&out, out.empty() ? "" : " ", absl::StrFormat("%.2f %.2f", p.x(), p.y()));
  return out;
}

std::string Row(const roi::FrameDetections& frame, const roi::RoiDetection& d) {
  return absl::StrFormat("%d,%d,%d,%d,%.4f,%d,\"%s\"", frame.frame_index, frame.timestamp_ns, d.roi_id, d.part,
                         d.score, d.inliers, PolygonText(d.polygon_px));
}

struct Tables {
  std::string kept = "frame_index,timestamp_ns,roi_id,part,score,inliers,polygon_px\n";
  std::string rejected = "frame_index,timestamp_ns,roi_id,part,score,inliers,polygon_px,reason\n";
  std::map<int, json> per_roi;  // roi id -> counts
  int64_t kept_count = 0;
  std::map<std::string, int64_t> rejected_by_reason;

  void Add(const roi::FrameDetections& frame) {
    for (const roi::RoiDetection& d : frame.detections) {
      json& counts = per_roi[d.roi_id];
      if (counts.is_null()) counts = {{"detections", 0}, {"polygon", 0}, {"lookalike", 0}, {"temporal", 0}};
      if (d.rejection == roi::RejectionReason::kNone) {
        absl::StrAppend(&kept, Row(frame, d), "\n");
        counts["detections"] = counts["detections"].get<int64_t>() + 1;
        ++kept_count;
      } else {
        const std::string reason = roi::RejectionReasonName(d.rejection);
        absl::StrAppend(&rejected, Row(frame, d), ",", reason, "\n");
        counts[reason] = counts[reason].get<int64_t>() + 1;
        ++rejected_by_reason[reason];
      }
    }
  }
};

}  // namespace

absl::StatusOr<DetectRoisParameters> DetectRoisParametersFrom(const json& p) {
  A3D_RETURN_IF_ERROR(CheckParameterKeys(
      p, {"definitions", "frame_stride", "ratio", "min_inliers", "ransac_threshold_px", "max_instances_per_reference",
          "min_area_px", "lookalike_iou", "temporal_window_s", "temporal_support_window_s", "temporal_max_corner_error", "require_temporal_support",
          "frame_max_features", "scan_id"}));
  DetectRoisParameters out;
  roi::RoiDetectorOptions& o = out.detector;
  A3D_ASSIGN_OR_RETURN(out.definitions, StringParameter(p, "definitions", ""));
  A3D_ASSIGN_OR_RETURN(out.frame_stride, IntParameterIn(p, "frame_stride", 1, 1, 10000));
  A3D_ASSIGN_OR_RETURN(o.ratio, DoubleParameterIn(p, "ratio", o.ratio, 0.1, 1));
  A3D_ASSIGN_OR_RETURN(o.min_inliers, IntParameterIn(p, "min_inliers", o.min_inliers, 4, 10000));
  A3D_ASSIGN_OR_RETURN(o.ransac_threshold_px, DoubleParameterIn(p, "ransac_threshold_px", o.ransac_threshold_px, 0.1, 100));
  A3D_ASSIGN_OR_RETURN(o.max_instances_per_reference,
                       IntParameterIn(p, "max_instances_per_reference", o.max_instances_per_reference, 1, 100));
  A3D_ASSIGN_OR_RETURN(o.min_area_px, DoubleParameterIn(p, "min_area_px", o.min_area_px, 0, 1e8));
  A3D_ASSIGN_OR_RETURN(o.lookalike_iou, DoubleParameterIn(p, "lookalike_iou", o.lookalike_iou, 0.01, 0.99));
  A3D_ASSIGN_OR_RETURN(o.temporal_window_s, DoubleParameterIn(p, "temporal_window_s", o.temporal_window_s, 0, 60));
  A3D_ASSIGN_OR_RETURN(o.temporal_support_window_s,
                       DoubleParameterIn(p, "temporal_support_window_s", o.temporal_support_window_s, 0, 60));
  A3D_ASSIGN_OR_RETURN(o.temporal_max_corner_error,
                       DoubleParameterIn(p, "temporal_max_corner_error", o.temporal_max_corner_error, 0.001, 10));
  A3D_ASSIGN_OR_RETURN(o.require_temporal_support,
                       BoolParameter(p, "require_temporal_support", o.require_temporal_support));
  A3D_ASSIGN_OR_RETURN(o.frame_max_features, IntParameterIn(p, "frame_max_features", o.frame_max_features, 10, 100000));
  A3D_RETURN_IF_ERROR(o.Validate());
  return out;
}

absl::StatusOr<StageResult> RunDetectRois(const StageContext& context) {
  A3D_ASSIGN_OR_RETURN(const DetectRoisParameters parameters, DetectRoisParametersFrom(context.parameters));
  if (!context.subject_kind.empty() && context.subject_kind != "scan")
    return absl::InvalidArgumentError(absl::StrCat("detect-rois works on a scan, not a ", context.subject_kind));
  const auto start = StageClock::now();
  context.progress.Report(0.0, "reading the scan and the ROI definitions");
  std::optional<StageInput> definitions_input = FindStageInput(context, "definitions", parameters.definitions);
  // The server passes the study's definitions as a folder (the JSON with its images).
  if (definitions_input && std::filesystem::is_directory(definitions_input->path))
    definitions_input->path /= "roi_definitions.json";
  if (!definitions_input)
    return absl::FailedPreconditionError(
        "detect-rois needs the ROI definitions: upload them to the study (the server then passes them) or give "
        "--param definitions=roi_definitions.json (docs/rois.md)");
  A3D_ASSIGN_OR_RETURN(const std::vector<roi::RoiDefinition> definitions,
                       roi::ReadRoiDefinitionsJson(definitions_input->path));
  A3D_ASSIGN_OR_RETURN(std::vector<roi::RoiReference> references, roi::LoadRoiReferences(definitions));
  A3D_ASSIGN_OR_RETURN(const RgbdScan scan, ReadScan(context.input_dir));
  const VideoFrames video = FramesOf(scan);
  if (video.frames.empty()) return absl::InvalidArgumentError(absl::StrCat(context.input_dir.string(), ": the scan has no frames"));
  A3D_ASSIGN_OR_RETURN(std::unique_ptr<roi::RoiDetector> detector,
                       roi::RoiDetector::Create(std::move(references), parameters.detector));
  const double setup_s = SecondsSince(start);

  // Frames are detected in order and decided by the temporal filter as soon as every frame
  // within its window has been seen; older frames (and their features) are then let go.
  const auto detect_start = StageClock::now();
  const int64_t window_ns = static_cast<int64_t>(std::llround(parameters.detector.temporal_window_s * 1e9));
  std::vector<roi::FrameDetections> buffer;
  size_t decided = 0;  // buffer[0, decided) are decided
  Tables tables;
  int64_t frames_done = 0;
  auto decide_and_release = [&](int64_t newest_ns, bool flush) {
    size_t end = decided;
    while (end < buffer.size() && (flush || buffer[end].timestamp_ns + window_ns < newest_ns)) ++end;
    roi::FilterTemporally(parameters.detector, &buffer, decided, end);
    for (size_t i = decided; i < end; ++i) tables.Add(buffer[i]);
    decided = end;
    // A decided frame stays while it is within the window of a frame still to be decided
    // (or, when all are decided, of the newest, which the next frames follow).
    if (buffer.empty()) return;
    const int64_t oldest_needed_ns =
        (decided < buffer.size() ? buffer[decided].timestamp_ns : buffer.back().timestamp_ns) - window_ns;
    size_t drop = 0;
    while (drop < decided && buffer[drop].timestamp_ns < oldest_needed_ns) ++drop;
    buffer.erase(buffer.begin(), buffer.begin() + drop);
    decided -= drop;
  };
  for (size_t i = 0; i < video.frames.size(); i += parameters.frame_stride) {
    A3D_RETURN_IF_ERROR(context.progress.CheckCancelled("detect-rois"));
    const TimedFile& file = video.frames[i];
    A3D_ASSIGN_OR_RETURN(const features::RgbImage image, features::ReadRgbImage(scan.root / file.path));
    A3D_ASSIGN_OR_RETURN(roi::FrameDetections frame, detector->Detect(image, static_cast<int64_t>(i), file.timestamp_ns));
    buffer.push_back(std::move(frame));
    decide_and_release(file.timestamp_ns, false);
    ++frames_done;
    context.progress.Report(0.95 * static_cast<double>(i + 1) / video.frames.size(),
                            absl::StrCat("frame ", i + 1, " of ", video.frames.size(), ": ", tables.kept_count,
                                         " detections so far"));
  }
  decide_and_release(0, true);
  const double detect_s = SecondsSince(detect_start);

  context.progress.Report(0.97, "writing the detections");
  A3D_RETURN_IF_ERROR(WriteFileAtomically(context.output_dir / "detections.csv", tables.kept));
  A3D_RETURN_IF_ERROR(WriteFileAtomically(context.output_dir / "rejected.csv", tables.rejected));
  json per_roi = json::object();
  for (const auto& [id, counts] : tables.per_roi) per_roi[std::to_string(id)] = counts;
  json warnings = json::array();
  for (const std::string& skipped : detector->skipped_references()) warnings.push_back(absl::StrCat("left out: ", skipped));
  if (tables.kept_count == 0)
    warnings.push_back("no ROI was detected in any frame: is this the scan of the place the definitions show?");
  const json report = {
      {"source", video.source},
      {"frames", frames_done},
      {"frames_in_video", video.frames.size()},
      {"frame_stride", parameters.frame_stride},
      {"rois_defined", definitions.size()},
      {"references", detector->references().size()},
      {"references_left_out", detector->skipped_references().size()},
      {"detections", tables.kept_count},
      {"rejected", tables.rejected_by_reason},
      {"per_roi", per_roi},
      {"definitions", definitions_input->description},
      {"warnings", warnings},
      {"fps", detect_s > 0 ? frames_done / detect_s : 0.0},
      {"timings_s", {{"setup", setup_s}, {"detect", detect_s}, {"total", SecondsSince(start)}}}};
  A3D_RETURN_IF_ERROR(WriteFileAtomically(context.output_dir / "report.json", report.dump(2) + "\n"));
  StageResult result;
  result.summary = report;
  result.headline = absl::StrFormat("%d detections of %d ROIs in %d frames (%.2f fps)%s", tables.kept_count,
                                    std::count_if(tables.per_roi.begin(), tables.per_roi.end(),
                                                  [](const auto& e) { return e.second["detections"].template get<int64_t>() > 0; }),
                                    frames_done, detect_s > 0 ? frames_done / detect_s : 0.0,
                                    warnings.empty() ? "" : absl::StrCat("; ", warnings.size(), " warning(s), see report.json"));
  result.outputs = {{"detections", "detections.csv"}, {"rejected", "rejected.csv"}, {"summary", "report.json"}};
  return result;
}

}  // namespace a3d::workers

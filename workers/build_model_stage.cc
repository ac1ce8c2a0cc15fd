#include "workers/build_model_stage.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/scan/scan_reader.h"
#include "core/scan/tum_format.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d::workers {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

absl::StatusOr<int> BoundedIntParameter(const json& parameters, const std::string& key, int default_value, int min,
                                        int max) {
  A3D_ASSIGN_OR_RETURN(const int64_t value, IntParameter(parameters, key, default_value));
  if (value < min || value > max) {
    return absl::InvalidArgumentError(absl::StrCat("parameter '", key, "' must be in [", min, ", ", max, "], got ", value));
  }
  return static_cast<int>(value);
}

}  // namespace

absl::StatusOr<slam::ModelBuilderOptions> ModelBuilderOptionsFromParameters(const json& parameters) {
  A3D_RETURN_IF_ERROR(CheckParameterKeys(parameters, {"loop_closure", "global_bundle_adjustment",
                                                      "associate_across_passes", "global_ba_iterations",
                                                      "local_bundle_adjustment", "max_features",
                                                      "keyframe_max_interval_frames", "threads"}));
  slam::ModelBuilderOptions options;
  A3D_ASSIGN_OR_RETURN(options.loop_closure, BoolParameter(parameters, "loop_closure", options.loop_closure));
  A3D_ASSIGN_OR_RETURN(options.global_bundle_adjustment,
                       BoolParameter(parameters, "global_bundle_adjustment", options.global_bundle_adjustment));
  A3D_ASSIGN_OR_RETURN(options.associate_across_passes,
                       BoolParameter(parameters, "associate_across_passes", options.associate_across_passes));
  A3D_ASSIGN_OR_RETURN(options.global_ba_iterations,
                       BoundedIntParameter(parameters, "global_ba_iterations", options.global_ba_iterations, 1, 1000));
  A3D_ASSIGN_OR_RETURN(options.local_bundle_adjustment,
                       BoolParameter(parameters, "local_bundle_adjustment", options.local_bundle_adjustment));
  A3D_ASSIGN_OR_RETURN(options.sift.max_features,
                       BoundedIntParameter(parameters, "max_features", options.sift.max_features, 100, 20000));
  A3D_ASSIGN_OR_RETURN(options.keyframe_max_interval_frames,
                       BoundedIntParameter(parameters, "keyframe_max_interval_frames",
                                           options.keyframe_max_interval_frames, 1, 1000));
  A3D_ASSIGN_OR_RETURN(options.threads, BoundedIntParameter(parameters, "threads", options.threads, 1, 64));
  return options;
}

absl::StatusOr<StageResult> RunBuildModel(const StageContext& context) {
  A3D_ASSIGN_OR_RETURN(const slam::ModelBuilderOptions options, ModelBuilderOptionsFromParameters(context.parameters));
  if (!context.subject_kind.empty() && context.subject_kind != "scan") {
    return absl::InvalidArgumentError(
        absl::StrCat("build-model works on a scan, not a ", context.subject_kind));
  }
  context.progress.Report(0.0, "reading the scan");
  A3D_ASSIGN_OR_RETURN(const RgbdScan scan, ReadScan(context.input_dir));
  A3D_ASSIGN_OR_RETURN(const slam::Model model, slam::BuildModel(scan, options, context.progress));
  A3D_RETURN_IF_ERROR(slam::WriteModel(model, context.output_dir / "model"));
  A3D_RETURN_IF_ERROR(WriteFileAtomically(context.output_dir / "trajectory.txt", FormatTumTrajectory(model.trajectory)));
  A3D_RETURN_IF_ERROR(WriteFileAtomically(context.output_dir / "report.json", model.report.dump(2) + "\n"));
  StageResult result;
  result.summary = model.report;
  result.outputs = {{"model", "model"}, {"trajectory", "trajectory.txt"}, {"summary", "report.json"}};
  const json& report = model.report;
  result.headline = absl::StrFormat(
      "%d of %d frames tracked, %d keyframes, %d landmarks, %d loops closed, %.1f frames/s",
      report.value("tracked_frames", 0), report.value("frames", 0), report.value("keyframes", 0),
      report.value("landmarks", 0), report.value("loops_closed", 0), report.value("frames_per_second", 0.0));
  return result;
}

}  // namespace a3d::workers

#include "workers/stage.h"

#include <cmath>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/util/status.h"
#include "workers/build_model_stage.h"
#include "workers/detect_rois_stage.h"
#include "workers/fuse_mesh_stage.h"
#include "workers/ingest_stage.h"
#include "workers/localize_recording_stage.h"
#include "workers/map_gaze_stage.h"
#include "workers/project_rois_stage.h"
#include "workers/study_saliency_stage.h"

namespace a3d::workers {
namespace fs = std::filesystem;
using json = nlohmann::json;

const std::vector<StageInfo>& Stages() {
  static const std::vector<StageInfo> stages = {
      {"ingest", "validate and index an uploaded scan or ETG recording: summary.json and thumbnails", RunIngest},
      {"build-model", "RGB-D SLAM on a scan: keyframes, landmarks, retrieval index, trajectory, build report",
       RunBuildModel},
      {"fuse-mesh", "dense textured mesh of a scan: block TSDF fusion with the model's poses, marching cubes; PLY + glTF",
       RunFuseMesh},
      {"detect-rois",
       "the ROIs' reference images found in a scan's HD video: SIFT + homography, look-alike contest, temporal filter",
       RunDetectRois},
      {"project-rois",
       "2D ROI polygons of a scan's frames voted onto the mesh faces (visibility by ray casting), manual 3D ROIs: "
       "per-face ROI labels, ROI areas and components, the labelled mesh",
       RunProjectRois},
      {"localize-recording",
       "every scene frame of an ETG recording localized in the model: TUM trajectory, per-frame status, report",
       RunLocalizeRecording},
      {"map-gaze", "gaze of a recording cast into the mesh: 3D gaze hits, fixations (I-VT / I-DT), saliency heat map",
       RunMapGaze},
      {"study-saliency", "the saliency maps of a study's recordings (map-gaze's) added up on the mesh: PLY heat map",
       RunStudySaliency},
  };
  return stages;
}

std::vector<std::string> StageNames() {
  std::vector<std::string> names;
  for (const StageInfo& stage : Stages()) names.push_back(stage.name);
  return names;
}

absl::StatusOr<StageResult> RunStage(std::string_view type, const StageContext& context) {
  const StageInfo* info = nullptr;
  for (const StageInfo& stage : Stages()) {
    if (stage.name == type) info = &stage;
  }
  if (info == nullptr) {
    return absl::InvalidArgumentError(
        absl::StrCat("unknown stage '", ToAbsl(type), "' (known: ", absl::StrJoin(StageNames(), ", "), ")"));
  }
  std::error_code error;
  if (!fs::is_directory(context.input_dir, error)) {
    return absl::NotFoundError(absl::StrCat("input folder ", context.input_dir.string(), " does not exist"));
  }
  if (!fs::is_directory(context.output_dir, error)) {
    return absl::InternalError(absl::StrCat("output folder ", context.output_dir.string(), " does not exist"));
  }
  if (!context.parameters.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat("parameters of stage ", ToAbsl(type), " must be a JSON object"));
  }
  A3D_RETURN_IF_ERROR(context.progress.CheckCancelled(type));
  absl::StatusOr<StageResult> result = info->run(context);
  if (!result.ok()) return result.status();
  context.progress.Report(1.0, "done");
  return result;
}

bool IsBadInput(const absl::Status& status) {
  switch (status.code()) {
    case absl::StatusCode::kInvalidArgument:
    case absl::StatusCode::kNotFound:
    case absl::StatusCode::kDataLoss:
    case absl::StatusCode::kFailedPrecondition:
    case absl::StatusCode::kOutOfRange:
    case absl::StatusCode::kUnimplemented:
      return true;
    default:
      return false;
  }
}

namespace {

absl::Status WrongType(const std::string& key, const json& value, std::string_view wanted) {
  return absl::InvalidArgumentError(
      absl::StrCat("parameter '", key, "' must be ", ToAbsl(wanted), ", got ", value.dump()));
}

}  // namespace

absl::StatusOr<std::string> StringParameter(const json& parameters, const std::string& key,
                                            const std::string& default_value) {
  if (!parameters.contains(key)) return default_value;
  const json& value = parameters.at(key);
  if (!value.is_string()) return WrongType(key, value, "a string");
  return value.get<std::string>();
}

absl::StatusOr<int64_t> IntParameter(const json& parameters, const std::string& key, int64_t default_value) {
  if (!parameters.contains(key)) return default_value;
  const json& value = parameters.at(key);
  if (value.is_number_integer()) return value.get<int64_t>();
  // google.protobuf.Struct carries every number as a double.
  if (value.is_number_float() && std::isfinite(value.get<double>()) &&
      value.get<double>() == std::floor(value.get<double>())) {
    return static_cast<int64_t>(value.get<double>());
  }
  int64_t parsed = 0;
  if (value.is_string() && absl::SimpleAtoi(value.get<std::string>(), &parsed)) return parsed;
  return WrongType(key, value, "an integer");
}

absl::StatusOr<bool> BoolParameter(const json& parameters, const std::string& key, bool default_value) {
  if (!parameters.contains(key)) return default_value;
  const json& value = parameters.at(key);
  if (value.is_boolean()) return value.get<bool>();
  if (value == "true" || value == "1") return true;
  if (value == "false" || value == "0") return false;
  return WrongType(key, value, "true or false");
}

absl::StatusOr<int> IntParameterIn(const json& parameters, const std::string& key, int default_value, int min_value,
                                   int max_value) {
  A3D_ASSIGN_OR_RETURN(const int64_t value, IntParameter(parameters, key, default_value));
  if (value < min_value || value > max_value) {
    return absl::InvalidArgumentError(
        absl::StrCat("parameter '", key, "' must be in [", min_value, ", ", max_value, "], got ", value));
  }
  return static_cast<int>(value);
}

absl::StatusOr<double> DoubleParameterIn(const json& parameters, const std::string& key, double default_value,
                                         double min_value, double max_value) {
  if (!parameters.contains(key)) return default_value;
  const json& value = parameters.at(key);
  double number = 0;
  if (value.is_number()) {
    number = value.get<double>();
  } else if (!value.is_string() || !absl::SimpleAtod(value.get<std::string>(), &number)) {
    return WrongType(key, value, "a number");
  }
  if (!(number >= min_value && number <= max_value)) {  // NaN fails too
    return absl::InvalidArgumentError(
        absl::StrCat("parameter '", key, "' must be in [", min_value, ", ", max_value, "], got ", value.dump()));
  }
  return number;
}

std::optional<StageInput> FindStageInput(const StageContext& context, const std::string& name,
                                         const std::string& path_parameter) {
  if (const auto input = context.input_files.find(name); input != context.input_files.end()) {
    return StageInput{input->second, absl::StrCat("job input '", name, "'")};
  }
  if (path_parameter.empty()) return std::nullopt;
  fs::path path = path_parameter;
  if (path.is_relative()) path = context.input_dir / path;
  return StageInput{path, path.string()};
}

absl::Status CheckParameterKeys(const json& parameters, const std::vector<std::string>& known) {
  for (const auto& [key, value] : parameters.items()) {
    if (std::find(known.begin(), known.end(), key) == known.end()) {
      return absl::InvalidArgumentError(
          absl::StrCat("unknown parameter '", key, "' (known: ", absl::StrJoin(known, ", "), ")"));
    }
  }
  return absl::OkStatus();
}

absl::Status AddParameter(const std::string& key_equals_value, json* parameters) {
  const size_t equals = key_equals_value.find('=');
  if (equals == std::string::npos || equals == 0) {
    return absl::InvalidArgumentError(absl::StrCat("--param '", key_equals_value, "': expected key=value"));
  }
  (*parameters)[key_equals_value.substr(0, equals)] = key_equals_value.substr(equals + 1);
  return absl::OkStatus();
}

}  // namespace a3d::workers

#include "workers/study_saliency_stage.h"

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/gaze/saliency.h"
#include "core/mesh/ply_io.h"
#include "core/util/file_io.h"
#include "core/util/status.h"
#include "workers/gaze_tables.h"

namespace a3d::workers {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

constexpr char kValuesFile[] = "saliency_values.csv";

// The recording folders under `dir` in name order (a stable sum and report).
std::vector<fs::path> RecordingFolders(const fs::path& dir) {
  std::vector<fs::path> folders;
  std::error_code error;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir, error)) {
    if (entry.is_directory(error)) folders.push_back(entry.path());
  }
  std::sort(folders.begin(), folders.end());
  return folders;
}

}  // namespace

absl::StatusOr<StageResult> RunStudySaliency(const StageContext& context) {
  A3D_RETURN_IF_ERROR(CheckParameterKeys(context.parameters, {"mesh"}));
  A3D_ASSIGN_OR_RETURN(const std::string mesh_parameter, StringParameter(context.parameters, "mesh", ""));
  const std::optional<StageInput> mesh_input = FindStageInput(context, "mesh", mesh_parameter);
  if (!mesh_input) {
    return absl::FailedPreconditionError(
        "study-saliency needs the mesh map-gaze used: give --param mesh=FILE.ply (or the job input 'mesh')");
  }
  context.progress.Report(0.0, "reading the mesh");
  A3D_ASSIGN_OR_RETURN(TriangleMesh mesh, ReadPly(mesh_input->path));
  std::vector<double> sum(mesh.vertices.size(), 0.0);
  json summed = json::array(), skipped = json::array();
  const std::vector<fs::path> folders = RecordingFolders(context.input_dir);
  for (size_t i = 0; i < folders.size(); ++i) {
    A3D_RETURN_IF_ERROR(context.progress.CheckCancelled("study-saliency"));
    const std::string name = folders[i].filename().string();
    if (!fs::exists(folders[i] / kValuesFile)) {
      skipped.push_back(name);
      continue;
    }
    A3D_ASSIGN_OR_RETURN(const std::vector<double> values,
                         ReadSaliencyValues(folders[i] / kValuesFile, mesh.vertices.size()));
    for (size_t v = 0; v < values.size(); ++v) sum[v] += values[v];
    summed.push_back({{"recording", name}, {"max", values.empty() ? 0.0 : *std::max_element(values.begin(), values.end())}});
    context.progress.Report(0.1 + 0.7 * static_cast<double>(i + 1) / static_cast<double>(folders.size()), "adding maps");
  }
  if (summed.empty()) {
    return absl::FailedPreconditionError(absl::StrCat(context.input_dir.string(), ": no sub-folder has ", kValuesFile,
                                                      ": run map-gaze on the study's recordings first"));
  }
  mesh.vertex_colors = gaze::HeatMapColours(sum);
  A3D_RETURN_IF_ERROR(WritePly(mesh, context.output_dir / "saliency.ply"));
  A3D_RETURN_IF_ERROR(WriteSaliencyValues(sum, context.output_dir / kValuesFile));
  const double max_value = sum.empty() ? 0.0 : *std::max_element(sum.begin(), sum.end());
  const json report = {{"mesh", {{"source", mesh_input->description}, {"vertices", mesh.vertices.size()}}},
                       {"recordings", summed},
                       {"skipped_folders", skipped},
                       {"saliency_max", max_value},
                       {"saliency_vertices", std::count_if(sum.begin(), sum.end(), [](double v) { return v != 0; })}};
  A3D_RETURN_IF_ERROR(WriteFileAtomically(context.output_dir / "report.json", report.dump(2) + "\n"));
  StageResult result;
  result.summary = report;
  result.outputs = {{"saliency", "saliency.ply"}, {"saliency_values", kValuesFile}, {"summary", "report.json"}};
  result.headline = absl::StrFormat("study saliency of %d recordings on %d vertices, max %.3g", summed.size(),
                                    report["saliency_vertices"].get<int64_t>(), max_value);
  return result;
}

}  // namespace a3d::workers

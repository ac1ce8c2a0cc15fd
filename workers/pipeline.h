#pragma once
// `a3d-worker run all`: every stage, in order, on a capture folder with the layout a3d-sim
// writes (docs/formats.md, "Synthetic capture"): DIR/scan and DIR/recordings/<participant>.
// Outputs go where a3d-eval looks for them (core/eval/dataset_layout.h ResultPaths): ingest
// writes OUT/ingest/scan and OUT/ingest/recordings/<participant>, build-model OUT/slam,
// fuse-mesh OUT/mesh, localize-recording OUT/localization/<participant>, map-gaze
// OUT/gaze/<participant>.

#include <filesystem>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "workers/stage.h"

namespace a3d::workers {

struct CaptureFolder {
  std::filesystem::path data_dir;
  std::filesystem::path scan_dir;  // empty when the capture has no scan
  std::vector<std::pair<std::string, std::filesystem::path>> recordings;  // participant, folder; sorted
};

// NotFound when `data_dir` has neither scan/ nor recordings/<participant>/.
absl::StatusOr<CaptureFolder> ReadCaptureFolder(const std::filesystem::path& data_dir);

// One stage on one subject.
struct PipelineTask {
  std::string stage;
  std::string subject;               // "scan", "recordings/P01", ...
  std::string subject_kind;          // "scan", "recording", "study"
  std::filesystem::path input_dir;
  std::filesystem::path output_dir;  // created empty before the stage runs
  nlohmann::json parameters = nlohmann::json::object();
  // Non-empty: the task cannot run because an earlier task it needs failed or did not run
  // (e.g. no model for localize-recording); it is reported as skipped with this reason,
  // which is not a failure of the run.
  std::string skip_reason{};
};

// One entry per stage of `run all`, in run order. `tasks` is called when the step's turn
// comes, so it may use what earlier steps wrote under `out_dir`.
struct PipelineStep {
  std::string stage;
  std::function<std::vector<PipelineTask>(const CaptureFolder& capture, const std::filesystem::path& out_dir)> tasks;
};
const std::vector<PipelineStep>& PipelineSteps();

struct TaskOutcome {
  PipelineTask task;
  absl::Status status;
  StageResult result;  // when status is OK
  bool skipped = false;  // status OK, result.headline = the task's skip_reason
  double seconds = 0;
};

struct PipelineOptions {
  // Called after each task (for printing as it goes).
  std::function<void(const TaskOutcome&)> on_task;
  Progress progress;  // fraction over all tasks; the cancel check stops before the next task
};

// Runs every step; a failed task is reported and the rest still run. `out_dir` must not
// exist or be empty. Errors only for an unreadable capture or an unusable `out_dir`.
absl::StatusOr<std::vector<TaskOutcome>> RunPipeline(const std::filesystem::path& data_dir,
                                                     const std::filesystem::path& out_dir,
                                                     const PipelineOptions& options);

}  // namespace a3d::workers

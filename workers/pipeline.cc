#include "workers/pipeline.h"

#include <algorithm>
#include <chrono>

#include "absl/strings/str_cat.h"
#include "core/util/status.h"

namespace a3d::workers {
namespace fs = std::filesystem;

namespace {

// Ingest runs on the scan and on every recording, each into OUT/ingest/<subject>.
std::vector<PipelineTask> IngestTasks(const CaptureFolder& capture, const fs::path& out_dir) {
  std::vector<PipelineTask> tasks;
  if (!capture.scan_dir.empty()) {
    tasks.push_back({"ingest", "scan", "scan", capture.scan_dir, out_dir / "ingest" / "scan"});
  }
  for (const auto& [participant, dir] : capture.recordings) {
    const std::string subject = absl::StrCat("recordings/", participant);
    tasks.push_back({"ingest", subject, "recording", dir, out_dir / "ingest" / subject});
  }
  return tasks;
}

// The model of the scan, into OUT/slam (a3d-eval scores OUT/slam/trajectory.txt).
std::vector<PipelineTask> BuildModelTasks(const CaptureFolder& capture, const fs::path& out_dir) {
  if (capture.scan_dir.empty()) return {};
  return {{"build-model", "scan", "scan", capture.scan_dir, out_dir / "slam"}};
}

// The mesh of the scan, into OUT/mesh (a3d-eval scores OUT/mesh/mesh.ply), fused with the
// model's poses when build-model succeeded, else with the scan's own trajectory.
std::vector<PipelineTask> FuseMeshTasks(const CaptureFolder& capture, const fs::path& out_dir) {
  if (capture.scan_dir.empty()) return {};
  PipelineTask task{"fuse-mesh", "scan", "scan", capture.scan_dir, out_dir / "mesh"};
  std::error_code error;
  const fs::path model_trajectory = out_dir / "slam" / "trajectory.txt";
  if (fs::exists(model_trajectory, error)) task.parameters["trajectory"] = fs::absolute(model_trajectory).string();
  return {task};
}

bool Exists(const fs::path& path) {
  std::error_code error;
  return fs::exists(path, error);
}

// The ROI definitions a capture brings along (a3d-sim writes them; docs/rois.md).
fs::path RoiDefinitions(const CaptureFolder& capture) {
  return capture.data_dir / "references" / "roi_definitions.json";
}

// The ROIs' reference images found in the scan's HD video, into OUT/roi2d (a3d-eval scores
// detections.csv there), and carried to every frame through OUT/mesh/mesh.ply and the
// model's poses when fuse-mesh and build-model succeeded. Skipped when the capture has no
// ROI definitions.
std::vector<PipelineTask> DetectRoisTasks(const CaptureFolder& capture, const fs::path& out_dir) {
  if (capture.scan_dir.empty()) return {};
  PipelineTask task{"detect-rois", "scan", "scan", capture.scan_dir, out_dir / "roi2d"};
  task.parameters["definitions"] = fs::absolute(RoiDefinitions(capture)).string();
  const fs::path mesh = out_dir / "mesh" / "mesh.ply", trajectory = out_dir / "slam" / "trajectory.txt";
  if (Exists(mesh) && Exists(trajectory)) {
    task.parameters["mesh"] = fs::absolute(mesh).string();
    task.parameters["trajectory"] = fs::absolute(trajectory).string();
  }
  if (!Exists(RoiDefinitions(capture)))
    task.skip_reason = absl::StrCat("no ROI definitions: ", RoiDefinitions(capture).string(), " not found");
  return {task};
}

// The detections projected onto OUT/mesh/mesh.ply with the model's poses, into
// OUT/roi3d/auto (a3d-eval scores roi_faces.csv there; map-gaze then uses mesh_rois.ply).
std::vector<PipelineTask> ProjectRoisTasks(const CaptureFolder& capture, const fs::path& out_dir) {
  if (capture.scan_dir.empty()) return {};
  PipelineTask task{"project-rois", "scan", "scan", capture.scan_dir, out_dir / "roi3d" / "auto"};
  const fs::path mesh = out_dir / "mesh" / "mesh.ply", trajectory = out_dir / "slam" / "trajectory.txt";
  const fs::path polygons = out_dir / "roi2d" / "detections.csv";
  task.parameters["mesh"] = fs::absolute(mesh).string();
  task.parameters["trajectory"] = fs::absolute(trajectory).string();
  task.parameters["polygons"] = fs::absolute(polygons).string();
  task.parameters["definitions"] = fs::absolute(RoiDefinitions(capture)).string();
  if (!Exists(polygons)) {
    task.skip_reason = "no ROI detections: detect-rois of the scan did not succeed";
  } else if (!Exists(mesh)) {
    task.skip_reason = "no mesh: fuse-mesh of the scan did not succeed";
  } else if (!Exists(trajectory)) {
    task.skip_reason = "no model trajectory: build-model of the scan did not succeed";
  }
  return {task};
}

// Every recording localized in the scan's model (OUT/slam/model), into
// OUT/localization/<participant> (a3d-eval scores camera_trajectory.txt there). Skipped
// when there is no model or the recording's ingest failed.
std::vector<PipelineTask> LocalizeRecordingTasks(const CaptureFolder& capture, const fs::path& out_dir) {
  std::vector<PipelineTask> tasks;
  const fs::path model = out_dir / "slam" / "model";
  for (const auto& [participant, dir] : capture.recordings) {
    const std::string subject = absl::StrCat("recordings/", participant);
    PipelineTask task{"localize-recording", subject, "recording", dir, out_dir / "localization" / participant};
    task.parameters["model"] = fs::absolute(model).string();
    if (!Exists(model / "model.json")) {
      task.skip_reason = capture.scan_dir.empty() ? "no model: the capture has no scan"
                                                  : "no model: build-model of the scan did not succeed";
    } else if (!Exists(out_dir / "ingest" / subject)) {
      task.skip_reason = absl::StrCat("the ingest of ", subject, " did not succeed");
    }
    tasks.push_back(std::move(task));
  }
  return tasks;
}

// Every recording's gaze cast into OUT/mesh/mesh.ply with its localized poses, into
// OUT/gaze/<participant> (a3d-eval scores gaze_hits.csv and fixations.csv there).
std::vector<PipelineTask> MapGazeTasks(const CaptureFolder& capture, const fs::path& out_dir) {
  std::vector<PipelineTask> tasks;
  // The mesh with ROI labels when project-rois made one, so gaze hits carry ROI ids.
  const fs::path labelled = out_dir / "roi3d" / "auto" / "mesh_rois.ply";
  const fs::path mesh = Exists(labelled) ? labelled : out_dir / "mesh" / "mesh.ply";
  for (const auto& [participant, dir] : capture.recordings) {
    const std::string subject = absl::StrCat("recordings/", participant);
    const fs::path trajectory = out_dir / "localization" / participant / "camera_trajectory.txt";
    PipelineTask task{"map-gaze", subject, "recording", dir, out_dir / "gaze" / participant};
    task.parameters["mesh"] = fs::absolute(mesh).string();
    task.parameters["trajectory"] = fs::absolute(trajectory).string();
    // The scan's free space, which fuse-mesh writes beside the mesh (rays through holes).
    if (const fs::path free_space = out_dir / "mesh" / "free_space.bin"; Exists(free_space)) {
      task.parameters["free_space"] = fs::absolute(free_space).string();
    }
    if (!Exists(mesh)) {
      task.skip_reason = "no mesh: fuse-mesh of the scan did not succeed";
    } else if (!Exists(trajectory)) {
      task.skip_reason = absl::StrCat("no camera trajectory: localize-recording of ", subject, " did not succeed");
    }
    tasks.push_back(std::move(task));
  }
  return tasks;
}

// The study's saliency, every recording's map from OUT/gaze/<participant>/ added up on
// OUT/mesh/mesh.ply, into OUT/saliency.
std::vector<PipelineTask> StudySaliencyTasks(const CaptureFolder& capture, const fs::path& out_dir) {
  if (capture.recordings.empty()) return {};
  PipelineTask task{"study-saliency", "study", "study", out_dir / "gaze", out_dir / "saliency"};
  task.parameters["mesh"] = fs::absolute(out_dir / "mesh" / "mesh.ply").string();
  bool any_map = false;
  for (const auto& [participant, dir] : capture.recordings) {
    any_map = any_map || Exists(out_dir / "gaze" / participant / "saliency_values.csv");
  }
  if (!any_map) task.skip_reason = "no saliency map: map-gaze did not succeed on any recording";
  return {task};
}

absl::Status PrepareOutput(const fs::path& dir) {
  std::error_code error;
  if (fs::exists(dir, error) && !fs::is_empty(dir, error)) {
    return absl::AlreadyExistsError(absl::StrCat(dir.string(), ": already exists and is not empty"));
  }
  fs::create_directories(dir, error);
  if (error) return absl::PermissionDeniedError(absl::StrCat(dir.string(), ": cannot create: ", error.message()));
  return absl::OkStatus();
}

TaskOutcome RunTask(const PipelineTask& task, const Progress& progress) {
  TaskOutcome outcome;
  outcome.task = task;
  if (!task.skip_reason.empty()) {
    outcome.skipped = true;
    outcome.result.headline = task.skip_reason;
    return outcome;
  }
  const auto start = StageClock::now();
  outcome.status = PrepareOutput(task.output_dir);
  if (outcome.status.ok()) {
    StageContext context{task.input_dir, task.output_dir, task.parameters, task.subject_kind, progress, {}};
    absl::StatusOr<StageResult> result = RunStage(task.stage, context);
    outcome.status = result.status();
    if (result.ok()) outcome.result = *std::move(result);
  }
  if (!outcome.status.ok()) {
    // No half-written outputs for a3d-eval or a later stage to pick up.
    std::error_code error;
    fs::remove_all(task.output_dir, error);
  }
  outcome.seconds = SecondsSince(start);
  return outcome;
}

}  // namespace

absl::StatusOr<CaptureFolder> ReadCaptureFolder(const fs::path& data_dir) {
  CaptureFolder capture;
  capture.data_dir = data_dir;
  std::error_code error;
  if (!fs::is_directory(data_dir, error)) return absl::NotFoundError(absl::StrCat(data_dir.string(), ": no such folder"));
  if (fs::is_directory(data_dir / "scan", error)) capture.scan_dir = data_dir / "scan";
  const fs::path recordings = data_dir / "recordings";
  if (fs::is_directory(recordings, error)) {
    for (fs::directory_iterator it(recordings, error); !error && it != fs::directory_iterator(); it.increment(error)) {
      const std::string name = it->path().filename().string();
      if (it->is_directory(error) && !name.empty() && name.front() != '.') capture.recordings.emplace_back(name, it->path());
    }
    if (error) return absl::UnavailableError(absl::StrCat(recordings.string(), ": cannot list: ", error.message()));
    std::sort(capture.recordings.begin(), capture.recordings.end());
  }
  if (capture.scan_dir.empty() && capture.recordings.empty()) {
    return absl::NotFoundError(absl::StrCat(data_dir.string(),
                                            ": not a capture folder (looked for scan/ and recordings/<participant>/)"));
  }
  return capture;
}

const std::vector<PipelineStep>& PipelineSteps() {
  static const std::vector<PipelineStep> steps = {
      {"ingest", IngestTasks},
      {"build-model", BuildModelTasks},
      {"fuse-mesh", FuseMeshTasks},
      {"detect-rois", DetectRoisTasks},
      {"project-rois", ProjectRoisTasks},
      {"localize-recording", LocalizeRecordingTasks},
      {"map-gaze", MapGazeTasks},
      {"study-saliency", StudySaliencyTasks},
  };
  return steps;
}

absl::StatusOr<std::vector<TaskOutcome>> RunPipeline(const fs::path& data_dir, const fs::path& out_dir,
                                                     const PipelineOptions& options) {
  A3D_ASSIGN_OR_RETURN(const CaptureFolder capture, ReadCaptureFolder(data_dir));
  A3D_RETURN_IF_ERROR(PrepareOutput(out_dir));
  std::vector<TaskOutcome> outcomes;
  const double step_share = 1.0 / static_cast<double>(PipelineSteps().size());
  for (size_t s = 0; s < PipelineSteps().size(); ++s) {
    const PipelineStep& step = PipelineSteps()[s];
    const std::vector<PipelineTask> tasks = step.tasks(capture, out_dir);
    for (size_t t = 0; t < tasks.size(); ++t) {
      A3D_RETURN_IF_ERROR(options.progress.CheckCancelled(absl::StrCat(tasks[t].stage, " ", tasks[t].subject)));
      const double base = step_share * (static_cast<double>(s) + static_cast<double>(t) / tasks.size());
      const double share = step_share / static_cast<double>(tasks.size());
      const Progress task_progress(
          [&, base, share](double fraction, std::string_view message) {
            options.progress.Report(base + share * fraction,
                                    absl::StrCat(tasks[t].stage, " ", tasks[t].subject, ": ", ToAbsl(message)));
          },
          [&] { return options.progress.IsCancelled(); });
      outcomes.push_back(RunTask(tasks[t], task_progress));
      if (options.on_task) options.on_task(outcomes.back());
    }
  }
  return outcomes;
}

}  // namespace a3d::workers

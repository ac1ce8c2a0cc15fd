#pragma once
// Scores a pipeline's results folder against a synthetic data set's ground truth: one JSON
// object with a section per stage that has output (docs/evaluation.md):
//   slam, mesh, localization, gaze, fixations, roi2d, roi3d, aoi  (+ "alignment", the frame
//   mapping)
// and the converse: the ground truth written in the results layout, which must score as
// perfect (the evaluator's self-check).

#include <filesystem>

#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/eval/mesh_metrics.h"
#include "core/eval/observed_surface.h"
#include "core/eval/roi2d_metrics.h"
#include "core/eval/trajectory_metrics.h"

namespace a3d {

struct EvaluationOptions {
  TrajectoryErrorOptions trajectory;
  // The results' 3D outputs (mesh, localization poses, gaze points, ROI faces) are in the
  // SLAM map frame. When true and OUT/slam/trajectory.txt exists, they are mapped into the
  // true world frame with the SLAM trajectory's ATE alignment; otherwise they are taken to
  // be in the true world frame already.
  bool align_to_slam_trajectory = true;
  MeshMetricsOptions mesh;
  // Completeness is measured on the true surface the scan measured (ScanObservedSurface)
  // when D has the scan's true trajectory and camera; false, or without them, on the faces
  // flagged visible in scene.ply.
  bool completeness_on_observed_surface = true;
  ObservedSurfaceOptions observed_surface;
  // When set, the true-surface samples the mesh does not cover are written here (PLY points).
  std::filesystem::path uncovered_samples_ply;
  Roi2dOptions roi2d;
  absl::Status Validate() const;
};

// `data_dir` = D (with D/groundtruth), `results_dir` = OUT. Sections whose result files are
// absent are left out; NotFound when OUT has none of them. Malformed or missing files give
// errors naming the file (and line).
absl::StatusOr<nlohmann::json> EvaluateResults(const std::filesystem::path& data_dir,
                                               const std::filesystem::path& results_dir,
                                               const EvaluationOptions& options = {});

// The part of D's true scene its scan measured: the frames of
// D/groundtruth/scan_trajectory.txt through the camera of D/scan/camera.json, with the depth
// range and grazing limit of D/config.json's "depth" section replacing those of `options`
// (when the file or keys are absent, `options` stands). `truth_scene` holds scene.ply.
absl::StatusOr<ObservedSurface> ScanObservedSurface(const std::filesystem::path& data_dir,
                                                    const RaycastScene& truth_scene,
                                                    ObservedSurfaceOptions options = {});

// Writes D's ground truth into `results_dir` in the results layout: slam trajectory = true
// scan trajectory, mesh = scene.ply, localization = true ETG camera trajectories, gaze hits
// = true gaze points, fixations = the true fixation runs, roi2d = true polygons, roi3d auto
// and manual = true face ROI ids, aoi = true statistics. Existing files there are replaced.
absl::Status WriteGroundTruthResults(const std::filesystem::path& data_dir,
                                     const std::filesystem::path& results_dir);

}  // namespace a3d

#pragma once
// Stage "build-model": the visual model of a scan (core/slam/model_builder.h). Writes
//   model/          the model folder (core/slam/model.h: keyframes, landmarks, retrieval
//                   index, trajectory, model.json with the build report)
//   trajectory.txt  TUM, world_from_camera of every tracked scan frame (what a3d-eval scores
//                   as slam/trajectory.txt)
//   report.json     the build report: frames, keyframes, landmarks, loops closed, gaps,
//                   timings per phase
// and returns them as outputs "model" (a folder), "trajectory" and "summary".
//
// Parameters (all optional): loop_closure (bool, true), global_bundle_adjustment (bool,
// true), global_ba_iterations (int, 10), associate_across_passes (bool, true: match every
// keyframe to the other passes' landmarks before the global BA), local_bundle_adjustment
// (bool, true), max_features (int, 1500, SIFT keypoints per keyframe),
// keyframe_max_interval_frames (int, 20), threads (int, 2).

#include "absl/status/statusor.h"
#include "core/slam/model_builder.h"
#include "workers/stage.h"

namespace a3d::workers {

absl::StatusOr<slam::ModelBuilderOptions> ModelBuilderOptionsFromParameters(const nlohmann::json& parameters);

absl::StatusOr<StageResult> RunBuildModel(const StageContext& context);

}  // namespace a3d::workers

#pragma once
// Stage "study-saliency" (issue 7): the saliency map of a whole study, the per-recording maps
// that map-gaze wrote added up on the same mesh (each is fixation seconds spread by the
// Gaussian kernel, so the sum is the study's fixation seconds per vertex). Writes
//   saliency.ply          the mesh with heat-map vertex colours of the summed values
//   saliency_values.csv   vertex,value for every vertex with a non-zero sum
//   report.json           recordings summed (folder and its largest value), vertices, max
// and returns them as outputs "saliency", "saliency_values" and "summary".
//
// Input folder: one sub-folder per recording holding map-gaze's saliency_values.csv (what
// `run all` writes into OUT/gaze/<participant>/); sub-folders without it are listed in the
// report as skipped. The mesh: input file "mesh" or parameter `mesh` (the PLY map-gaze used:
// the values are per vertex of it). No recording with values is bad input (FailedPrecondition).

#include "absl/status/statusor.h"
#include "workers/stage.h"

namespace a3d::workers {

absl::StatusOr<StageResult> RunStudySaliency(const StageContext& context);

}  // namespace a3d::workers

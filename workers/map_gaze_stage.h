#pragma once
// Stage "map-gaze" (issue 7): an ETG recording's gaze in 3D. Every gaze sample is matched to
// the scene camera's pose at its own time (core/gaze/gaze_mapping.h), cast through the
// camera's own model into the mesh (nearest hit), fixations are detected on the world gaze
// directions (I-VT or I-DT, core/gaze/fixations.h) and the fixation points are accumulated on
// the mesh with a Gaussian kernel (core/gaze/saliency.h). Writes
//   gaze_hits.csv         one row per gaze sample (a3d-eval's gaze/<P>/gaze_hits.csv): the
//                         point, face, ROI, distance, ray and the status; samples that are
//                         invalid, outside the image, without a pose or hitting nothing keep
//                         their row with an empty point and the reason
//   fixations.csv         one row per fixation: times, samples, the point its mean ray hits
//   saliency.ply          the mesh with heat-map vertex colours
//   saliency_values.csv   vertex,value for every vertex with a non-zero value
//   report.json           samples, per-status counts, hit rate, fixations, saliency, seconds
// and returns them as outputs "gaze_hits", "fixations", "saliency", "saliency_values" and
// "summary" (docs/formats.md, "Gaze mapping results").
//
// Input folder: the recording (neutral format or any importer's). The mesh: the job's input
// file "mesh" (the server passes the newest fused mesh) or parameter `mesh` (a PLY); the
// scene camera's poses: input file "trajectory" (the server passes localize-recording's) or
// parameter `trajectory` (TUM). Paths are relative to the recording folder or absolute.
//
// Parameters (all optional): mesh, trajectory, format (auto), max_pose_gap_ms (70),
// max_distance_m (30), fixation_filter (ivt | idt), ivt_velocity_threshold_deg_s (30),
// ivt_velocity_window_ms (20), ivt_max_gap_fill_ms (75), ivt_merge_adjacent (true),
// ivt_merge_max_gap_ms (75), ivt_merge_max_angle_deg (0.5), ivt_min_duration_ms (60),
// idt_max_dispersion_deg (1.5), idt_min_duration_ms (80), idt_max_duration_ms (220),
// saliency_sigma_m (0.03), saliency_radius_sigmas (3), scan_id (read by the server only).

#include <string>

#include "absl/status/statusor.h"
#include "core/gaze/fixations.h"
#include "core/gaze/gaze_mapping.h"
#include "core/gaze/saliency.h"
#include "workers/stage.h"

namespace a3d::workers {

struct MapGazeParameters {
  std::string mesh;        // parameter `mesh`, empty when not given
  std::string trajectory;  // parameter `trajectory`, empty when not given
  std::string free_space;  // parameter `free_space` (fuse-mesh's free_space.bin), empty when not given
  bool check_unobserved = true;  // parameter `check_unobserved`: use the free space when there is one
  std::string format = "auto";
  gaze::GazeMappingOptions mapping;
  std::string fixation_filter = "ivt";  // "ivt" or "idt"
  gaze::IvtOptions ivt;
  gaze::IdtOptions idt;
  gaze::SaliencyOptions saliency;
};

absl::StatusOr<MapGazeParameters> MapGazeParametersFrom(const nlohmann::json& parameters);

absl::StatusOr<StageResult> RunMapGaze(const StageContext& context);

}  // namespace a3d::workers

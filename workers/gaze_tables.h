#pragma once
// The tables map-gaze writes (docs/formats.md, "Gaze mapping results"). gaze_hits.csv keeps
// a3d-eval's columns (timestamp_ns, point_x_m, point_y_m, point_z_m, face_id, roi_id; the
// reader looks columns up by name) and adds the status, the gaze pixel, the distance and
// the ray; fixations.csv has the columns a3d-eval's fixation section reads (start_ns,
// end_ns) and what a reader of the fixations wants beside them.

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/capture/recording.h"
#include "core/gaze/gaze_mapping.h"

namespace a3d::workers {

// One fixation with the point on the mesh its mean gaze ray hits (nullopt: none).
struct FixationRow {
  int64_t start_ns = 0;
  int64_t end_ns = 0;
  int samples = 0;
  std::optional<Eigen::Vector3d> point_world;
  int face_id = -1;
  int roi_id = -1;
  double dispersion_deg = 0;  // largest angle of a sample's direction from the mean direction
};

// `hits[i]` belongs to `samples[i]`; `face_roi` is the mesh's ROI id per face (may be empty).
absl::Status WriteGazeHitsTable(const std::vector<GazeSample>& samples, const std::vector<gaze::GazeHit>& hits,
                                const std::vector<int>& face_roi, const std::filesystem::path& path);
absl::Status WriteFixationsTable(const std::vector<FixationRow>& fixations, const std::filesystem::path& path);
// `vertex,value` for the vertices whose value is not 0.
absl::Status WriteSaliencyValues(const std::vector<double>& values, const std::filesystem::path& path);
// The values WriteSaliencyValues wrote, one per vertex of a mesh of `vertex_count` vertices
// (absent vertices 0). DataLoss naming the file and line for a bad row or a vertex out of
// range; NotFound when the file does not exist.
absl::StatusOr<std::vector<double>> ReadSaliencyValues(const std::filesystem::path& path, size_t vertex_count);

}  // namespace a3d::workers

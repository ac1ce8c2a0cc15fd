#pragma once
// The CSV tables of the ground truth (D/groundtruth/) and of pipeline results (OUT/), see
// docs/evaluation.md. Readers check every field; errors name the file, the line and the
// column ("gaze_hits.csv:17: column 'point_y_m': 'abc' is not a number").

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/eval/aoi_stats.h"
#include "core/eval/polygon_iou.h"

namespace a3d {

// One row of groundtruth/recordings/<participant>/gaze_truth.csv.
struct GazeTruthSample {
  int64_t timestamp_ns = 0;
  GazeEventType event = GazeEventType::kUnknown;
  Eigen::Vector2d gaze_px = Eigen::Vector2d::Zero();  // noise-free
  Eigen::Vector3d p_eye_world = Eigen::Vector3d::Zero();  // true scene-camera centre
  std::optional<Eigen::Vector3d> p_hit_world;          // nullopt: the ray hits nothing
  int face_id = -1;
  int roi_id = -1;
};

// One row of OUT/gaze/<participant>/gaze_hits.csv (points in the results' world frame).
struct GazeHit {
  int64_t timestamp_ns = 0;
  std::optional<Eigen::Vector3d> p_hit_world;
  int face_id = -1;
  int roi_id = -1;
};

// One row of OUT/gaze/<participant>/fixations.csv (the times are what is scored), or a
// true fixation.
struct FixationInterval {
  int64_t start_ns = 0;
  int64_t end_ns = 0;  // >= start_ns; the time of the fixation's last sample
};

// One row of roi2d.csv / detections.csv: an ROI's polygon in one HD frame.
struct RoiPolygon {
  int64_t frame_index = 0;
  int64_t timestamp_ns = 0;
  int roi_id = 0;
  Polygon2d polygon_px;
};

// One row of roi3d/auto.csv or manual.csv.
struct FaceRoiLabel {
  int face_id = 0;
  int roi_id = 0;
};

// One entry of groundtruth/rois.json.
struct RoiDefinition {
  int id = 0;
  std::string name;
  std::string product;
  std::vector<Eigen::Vector3d> corners_world;  // 4
};

absl::StatusOr<std::vector<GazeTruthSample>> ReadGazeTruthCsv(const std::filesystem::path& path);
// Columns are found by name; others (map-gaze writes the status, gaze pixel, distance and
// ray besides) are ignored.
absl::StatusOr<std::vector<GazeHit>> ReadGazeHitsCsv(const std::filesystem::path& path);
// Columns start_ns and end_ns (end >= start, rows in time order); others are ignored.
absl::StatusOr<std::vector<FixationInterval>> ReadFixationsCsv(const std::filesystem::path& path);
absl::StatusOr<std::vector<RoiPolygon>> ReadRoiPolygonsCsv(const std::filesystem::path& path);
// face_id must be in [0, face_count) (face_count < 0: only non-negative).
absl::StatusOr<std::vector<FaceRoiLabel>> ReadFaceRoiCsv(const std::filesystem::path& path,
                                                         int64_t face_count = -1);
absl::StatusOr<std::vector<RoiDefinition>> ReadRoisJson(const std::filesystem::path& path);

// Written atomically with numbers that read back exactly.
absl::Status WriteGazeHitsCsv(const std::vector<GazeHit>& hits, const std::filesystem::path& path);
// With map-gaze's columns (docs/formats.md); the point, face, ROI and dispersion empty / -1.
absl::Status WriteFixationsCsv(const std::vector<FixationInterval>& fixations, const std::filesystem::path& path);
// roi2d.csv's columns; coordinates that read back exactly.
absl::Status WriteRoiPolygonsCsv(const std::vector<RoiPolygon>& polygons, const std::filesystem::path& path);
absl::Status WriteFaceRoiCsv(const std::vector<FaceRoiLabel>& labels,
                             const std::filesystem::path& path);

// "x1 y1 x2 y2 ..." (at least 3 vertices) or nullopt.
std::optional<Polygon2d> ParsePolygonPx(std::string_view text);

}  // namespace a3d

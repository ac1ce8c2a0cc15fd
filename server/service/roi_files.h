#pragma once
// The ROI file formats of docs/rois.md as the server reads and writes them: the definitions
// (roi_definitions.json), a model's 3D ROIs (project-rois' rois.json and roi_faces.csv) and
// manual 2D polygons (detections.csv columns). Pure functions of text: every error names the
// file, the ROI (id or index), the part or the line, and the field.

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "attention3d/v1/rois.pb.h"

namespace a3d::server {

namespace pb = ::attention3d::v1;

inline constexpr char kRoiDefinitionsFile[] = "roi_definitions.json";

// roi_definitions.json -> ROIs whose parts have `part` and `image` (no blobs yet); unknown
// keys are ignored. The set is checked with ValidateRoiSet.
absl::StatusOr<std::vector<pb::Roi>> ParseRoiDefinitionsJson(std::string_view text, std::string_view source);

// ids > 0 and unique, names non-empty (at most 200 characters, no control characters) and
// unique, at least one part per ROI, `part` >= 0 and unique within the ROI, every image a
// relative '/' path without '.' or '..' components (and not roi_definitions.json itself).
absl::Status ValidateRoiSet(const std::vector<pb::Roi>& rois, std::string_view source);

// "ROI 3 ('cereal_a')": how messages name an ROI.
std::string RoiLabel(const pb::Roi& roi);

// The definitions in the docs/rois.md format, ROIs by id and parts by part number.
std::string RoiDefinitionsJson(const std::vector<pb::Roi>& rois);

// project-rois' rois.json -> its ROIs (id > 0 unique, faces >= 0, centroid of 3 numbers).
absl::StatusOr<std::vector<pb::ModelRoi>> ParseModelRoisJson(std::string_view text, std::string_view source);
// rois.json without ROI `roi_id` (other keys kept as they are).
absl::StatusOr<std::string> RemoveRoiFromModelRoisJson(std::string_view text, int64_t roi_id);

// roi_faces.csv (face_id,roi_id): one row per labelled face, face ids >= 0 and unique, ROI
// ids > 0. Returns the labelled faces per ROI id.
absl::StatusOr<std::map<int64_t, int64_t>> ParseRoiFacesCsv(std::string_view text, std::string_view source);
// roi_faces.csv without the rows of ROI `roi_id`, as face_id,roi_id.
absl::StatusOr<std::string> RemoveRoiFromRoiFacesCsv(std::string_view text, int64_t roi_id);

// Manual 3D ROIs (rois3d.json): {"rois": [{"id", and exactly one of "faces" (face ids),
// "box" {"min_m", "max_m"} or "polygon" {"vertices_m", "thickness_m"}}]}; the ids used,
// distinct and ascending. Face ids are checked against the mesh by project-rois.
absl::StatusOr<std::vector<int64_t>> ParseManualRois3dJson(std::string_view text, std::string_view source);

// Manual 2D polygons in detections.csv's columns: frame_index >= 0, timestamp_ns, roi_id > 0,
// polygon_px (at least 3 finite "x y" pairs); part (>= 0), score, inliers optional. Fills
// polygons, frames and roi_ids of the answer.
absl::StatusOr<pb::ScanRoiPolygons> ParseRoiPolygonsCsv(std::string_view text, std::string_view source);

}  // namespace a3d::server

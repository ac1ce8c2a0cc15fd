#pragma once
// The files of stage project-rois besides the CSV tables (docs/rois.md): the manual 3D ROIs
// it reads (rois3d.json), the ROI names from roi_definitions.json, and the rois.json it
// writes.

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "core/roi/roi_projection.h"

namespace a3d::workers {

// rois3d.json: {"rois": [{"id": 3, "faces": [...]} | {"id", "box": {"min_m", "max_m"}} |
// {"id", "polygon": {"vertices_m": [[x, y, z], ...], "thickness_m"}}]}, each entry with
// exactly one of faces / box / polygon. Errors name the file, line and key. The geometry is
// checked by roi::FacesOfManualRoi (the entries are named "rois3d.json rois[k] (id 3)").
absl::StatusOr<std::vector<roi::ManualRoi3d>> ReadRois3dJson(const std::filesystem::path& path);

// id -> name from roi_definitions.json (its `parts` are detect-rois' business). Ids must be
// positive and unique, names non-empty and unique.
absl::StatusOr<std::map<int, std::string>> ReadRoiNames(const std::filesystem::path& path);

// {"rois": [{"id", "name", "faces", "area_m2", "centroid_m", "components": [...]}]};
// `names` missing an id gives "roi <id>".
nlohmann::json RoisJson(const std::vector<roi::Roi3d>& rois, const std::map<int, std::string>& names);

std::string RoiName(const std::map<int, std::string>& names, int roi_id);

}  // namespace a3d::workers

#pragma once
// Results name ROIs by the lab's definition ids (docs/rois.md); the simulator's truth names
// every placement of a product as its own ROI (groundtruth/rois.json, with its product). This
// maps the true ROI ids onto the definitions: D/references/roi_definitions.json, or, for
// captures from before a3d-sim wrote it, the definitions derived from references.json by the
// same rule (roi::RoiDefinitionsFromReferences). A true ROI maps to the definition named
// after its product.

#include <filesystem>
#include <map>
#include <vector>

#include "absl/status/statusor.h"
#include "core/eval/result_tables.h"

namespace a3d {

using RoiIdMap = std::map<int, int>;  // true ROI id -> definition id

// true ROI id -> definition id; empty when the data set has no definitions or no rois.json
// (ids are then compared as they are). NotFound/InvalidArgument naming the file when a
// product has no definition.
absl::StatusOr<std::map<int, int>> DefinitionIdsOfTrueRois(const std::filesystem::path& data_dir);

// The id through the map (unchanged when the map is empty; -1 stays -1).
int DefinitionIdOf(const std::map<int, int>& ids, int true_roi_id);
void MapRoiIds(const std::map<int, int>& ids, std::vector<RoiPolygon>* polygons);
void MapRoiIds(const std::map<int, int>& ids, std::vector<int>* face_roi);

}  // namespace a3d

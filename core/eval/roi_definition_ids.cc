#include "core/eval/roi_definition_ids.h"

#include "absl/strings/str_cat.h"
#include "core/eval/dataset_layout.h"
#include "core/roi/roi_definitions.h"

namespace a3d {
namespace fs = std::filesystem;

absl::StatusOr<std::map<int, int>> DefinitionIdsOfTrueRois(const fs::path& data_dir) {
  const GroundTruthPaths truth(data_dir);
  const fs::path definitions_json = data_dir / "references" / "roi_definitions.json";
  const fs::path references_json = data_dir / "references" / "references.json";
  std::map<int, int> out;
  if (!fs::exists(truth.rois_json) || (!fs::exists(definitions_json) && !fs::exists(references_json))) return out;
  absl::StatusOr<std::vector<roi::RoiDefinition>> definitions =
      fs::exists(definitions_json) ? roi::ReadRoiDefinitionsJson(definitions_json)
                                   : roi::RoiDefinitionsFromReferences(references_json);
  if (!definitions.ok()) return definitions.status();
  std::map<std::string, int> id_of_name;
  for (const roi::RoiDefinition& d : *definitions) id_of_name[d.name] = d.id;
  absl::StatusOr<std::vector<RoiDefinition>> rois = ReadRoisJson(truth.rois_json);
  if (!rois.ok()) return rois.status();
  for (const RoiDefinition& roi : *rois) {
    const auto it = id_of_name.find(roi.product);
    if (it == id_of_name.end())
      return absl::InvalidArgumentError(absl::StrCat(truth.rois_json.string(), ": ROI ", roi.id, "'s product '",
                                                     roi.product, "' has no ROI definition of that name"));
    out[roi.id] = it->second;
  }
  return out;
}

int DefinitionIdOf(const std::map<int, int>& ids, int true_roi_id) {
  if (ids.empty() || true_roi_id < 0) return true_roi_id;
  const auto it = ids.find(true_roi_id);
  return it == ids.end() ? true_roi_id : it->second;
}

void MapRoiIds(const std::map<int, int>& ids, std::vector<RoiPolygon>* polygons) {
  for (RoiPolygon& p : *polygons) p.roi_id = DefinitionIdOf(ids, p.roi_id);
}

void MapRoiIds(const std::map<int, int>& ids, std::vector<int>* face_roi) {
  for (int& id : *face_roi) id = DefinitionIdOf(ids, id);
}

}  // namespace a3d

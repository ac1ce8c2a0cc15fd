#pragma once
// ROI definitions (docs/rois.md, "ROI definitions"): what a lab defines, an id, a name and
// one or more reference images (the ROI's parts). Every result refers to ROIs by that id.

#include <filesystem>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace a3d::roi {

struct RoiDefinitionPart {
  int part = 0;
  std::filesystem::path image;  // absolute after reading (resolved against the JSON's folder)
};

struct RoiDefinition {
  int id = 0;
  std::string name;
  std::vector<RoiDefinitionPart> parts;
};

// Reads and checks roi_definitions.json: ids positive and unique, names non-empty and unique,
// at least one part each, part numbers unique within an ROI, every image present. Errors name
// the file and the ROI (index, id) and field at fault. Images are not decoded here.
absl::StatusOr<std::vector<RoiDefinition>> ReadRoiDefinitionsJson(const std::filesystem::path& path);

// Writes them with image paths relative to the file's folder (atomically).
absl::Status WriteRoiDefinitionsJson(const std::vector<RoiDefinition>& definitions,
                                     const std::filesystem::path& path);

// The definitions a3d-sim writes for a capture, from its references/references.json
// ({"references": [{"product", "image", "roi_ids"}]}): one ROI per product, ids 1, 2, ... in
// the file's order, named after the product, its image as part 0.
absl::StatusOr<std::vector<RoiDefinition>> RoiDefinitionsFromReferences(const std::filesystem::path& references_json);

}  // namespace a3d::roi

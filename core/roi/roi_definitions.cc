#include "core/roi/roi_definitions.h"

#include <fstream>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/util/file_io.h"

namespace a3d::roi {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

absl::StatusOr<json> ReadJson(const fs::path& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat(path.string(), ": cannot open"));
  std::stringstream text;
  text << in.rdbuf();
  json parsed = json::parse(text.str(), nullptr, /*allow_exceptions=*/false);
  if (parsed.is_discarded()) return absl::InvalidArgumentError(absl::StrCat(path.string(), ": not valid JSON"));
  return parsed;
}

}  // namespace

absl::StatusOr<std::vector<RoiDefinition>> ReadRoiDefinitionsJson(const fs::path& path) {
  absl::StatusOr<json> parsed = ReadJson(path);
  if (!parsed.ok()) return parsed.status();
  const json& root = *parsed;
  if (!root.is_object() || !root.contains("rois") || !root["rois"].is_array())
    return absl::InvalidArgumentError(absl::StrCat(path.string(), ": expected {\"rois\": [...]}"));
  const fs::path folder = path.parent_path();
  std::vector<RoiDefinition> out;
  std::set<int> ids;
  std::set<std::string> names;
  for (size_t i = 0; i < root["rois"].size(); ++i) {
    const json& r = root["rois"][i];
    const std::string where = absl::StrCat(path.string(), ": rois[", i, "]");
    if (!r.is_object()) return absl::InvalidArgumentError(absl::StrCat(where, ": expected an object"));
    if (!r.contains("id") || !r["id"].is_number_integer() || r["id"].get<int64_t>() <= 0 ||
        r["id"].get<int64_t>() > 1'000'000'000)
      return absl::InvalidArgumentError(absl::StrCat(where, ": 'id' must be a positive integer"));
    RoiDefinition d;
    d.id = r["id"].get<int>();
    const std::string named = absl::StrCat(where, " (id ", d.id, ")");
    if (!ids.insert(d.id).second) return absl::InvalidArgumentError(absl::StrCat(named, ": id used twice"));
    if (!r.contains("name") || !r["name"].is_string() || r["name"].get<std::string>().empty())
      return absl::InvalidArgumentError(absl::StrCat(named, ": 'name' must be a non-empty string"));
    d.name = r["name"].get<std::string>();
    if (!names.insert(d.name).second)
      return absl::InvalidArgumentError(absl::StrCat(named, ": name '", d.name, "' used twice"));
    if (!r.contains("parts") || !r["parts"].is_array() || r["parts"].empty())
      return absl::InvalidArgumentError(absl::StrCat(named, ": 'parts' must be a non-empty array"));
    std::set<int> parts;
    for (size_t k = 0; k < r["parts"].size(); ++k) {
      const json& p = r["parts"][k];
      const std::string part_where = absl::StrCat(named, ": parts[", k, "]");
      if (!p.is_object() || !p.contains("image") || !p["image"].is_string() || p["image"].get<std::string>().empty())
        return absl::InvalidArgumentError(absl::StrCat(part_where, ": 'image' must be a non-empty string"));
      RoiDefinitionPart part;
      part.part = static_cast<int>(k);
      if (p.contains("part")) {
        if (!p["part"].is_number_integer() || p["part"].get<int64_t>() < 0)
          return absl::InvalidArgumentError(absl::StrCat(part_where, ": 'part' must be a non-negative integer"));
        part.part = p["part"].get<int>();
      }
      if (!parts.insert(part.part).second)
        return absl::InvalidArgumentError(absl::StrCat(part_where, ": part ", part.part, " used twice"));
      const fs::path image = p["image"].get<std::string>();
      part.image = image.is_absolute() ? image : folder / image;
      if (!fs::is_regular_file(part.image))
        return absl::NotFoundError(absl::StrCat(part_where, ": image ", part.image.string(), " does not exist"));
      d.parts.push_back(part);
    }
    out.push_back(std::move(d));
  }
  return out;
}

absl::Status WriteRoiDefinitionsJson(const std::vector<RoiDefinition>& definitions, const fs::path& path) {
  json rois = json::array();
  const fs::path folder = path.parent_path();
  for (const RoiDefinition& d : definitions) {
    json parts = json::array();
    for (const RoiDefinitionPart& p : d.parts) {
      const fs::path relative = p.image.is_absolute() ? p.image.lexically_relative(folder) : p.image;
      parts.push_back({{"part", p.part}, {"image", relative.generic_string()}});
    }
    rois.push_back({{"id", d.id}, {"name", d.name}, {"parts", parts}});
  }
  return WriteFileAtomically(path, json{{"rois", rois}}.dump(1) + "\n");
}

absl::StatusOr<std::vector<RoiDefinition>> RoiDefinitionsFromReferences(const fs::path& references_json) {
  absl::StatusOr<json> parsed = ReadJson(references_json);
  if (!parsed.ok()) return parsed.status();
  const json& root = *parsed;
  if (!root.is_object() || !root.contains("references") || !root["references"].is_array())
    return absl::InvalidArgumentError(absl::StrCat(references_json.string(), ": expected {\"references\": [...]}"));
  std::vector<RoiDefinition> out;
  for (size_t i = 0; i < root["references"].size(); ++i) {
    const json& r = root["references"][i];
    if (!r.is_object() || !r.contains("product") || !r["product"].is_string() || !r.contains("image") ||
        !r["image"].is_string())
      return absl::InvalidArgumentError(
          absl::StrCat(references_json.string(), ": references[", i, "] needs 'product' and 'image' strings"));
    RoiDefinition d;
    d.id = static_cast<int>(i) + 1;
    d.name = r["product"].get<std::string>();
    d.parts.push_back({0, references_json.parent_path() / r["image"].get<std::string>()});
    out.push_back(std::move(d));
  }
  return out;
}

}  // namespace a3d::roi

#include "workers/roi_files.h"

#include <set>

#include "absl/strings/str_cat.h"
#include "core/eval/json_text.h"
#include "core/eval/result_tables.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d::workers {
namespace {

using json = nlohmann::json;

absl::StatusOr<Eigen::Vector3d> Point(const JsonText& text, const json& value, const JsonKeyPath& path) {
  if (!value.is_array() || value.size() != 3 || !value[0].is_number() || !value[1].is_number() ||
      !value[2].is_number()) {
    return text.TypeError(path, "a point [x, y, z] in metres", value);
  }
  return Eigen::Vector3d(value[0].get<double>(), value[1].get<double>(), value[2].get<double>());
}

absl::StatusOr<const json*> Member(const JsonText& text, const json& object, const JsonKeyPath& path, const char* key) {
  const auto it = object.find(key);
  if (it == object.end()) return text.Error(path, absl::StrCat("missing key '", key, "'"));
  return &*it;
}

absl::Status ParseFaces(const JsonText& text, const json& faces, const JsonKeyPath& path, roi::ManualRoi3d* roi) {
  if (!faces.is_array()) return text.TypeError(path, "an array of face ids", faces);
  for (size_t k = 0; k < faces.size(); ++k) {
    if (!faces[k].is_number_integer()) {
      return text.TypeError(AppendKey(path, absl::StrCat("[", k, "]")), "a face id (integer)", faces[k]);
    }
    roi->faces.push_back(faces[k].get<int>());
  }
  roi->kind = roi::ManualRoi3d::Kind::kFaces;
  return absl::OkStatus();
}

absl::Status ParseBox(const JsonText& text, const json& box, const JsonKeyPath& path, roi::ManualRoi3d* roi) {
  if (!box.is_object()) return text.TypeError(path, "an object {\"min_m\", \"max_m\"}", box);
  A3D_ASSIGN_OR_RETURN(const json* min, Member(text, box, path, "min_m"));
  A3D_ASSIGN_OR_RETURN(const json* max, Member(text, box, path, "max_m"));
  A3D_ASSIGN_OR_RETURN(roi->box_min_world, Point(text, *min, AppendKey(path, "min_m")));
  A3D_ASSIGN_OR_RETURN(roi->box_max_world, Point(text, *max, AppendKey(path, "max_m")));
  roi->kind = roi::ManualRoi3d::Kind::kBox;
  return absl::OkStatus();
}

absl::Status ParsePolygon(const JsonText& text, const json& polygon, const JsonKeyPath& path, roi::ManualRoi3d* roi) {
  if (!polygon.is_object()) return text.TypeError(path, "an object {\"vertices_m\", \"thickness_m\"}", polygon);
  A3D_ASSIGN_OR_RETURN(const json* vertices, Member(text, polygon, path, "vertices_m"));
  const JsonKeyPath vertices_path = AppendKey(path, "vertices_m");
  if (!vertices->is_array()) return text.TypeError(vertices_path, "an array of points [x, y, z]", *vertices);
  for (size_t k = 0; k < vertices->size(); ++k) {
    A3D_ASSIGN_OR_RETURN(const Eigen::Vector3d p,
                         Point(text, (*vertices)[k], AppendKey(vertices_path, absl::StrCat("[", k, "]"))));
    roi->polygon_world.push_back(p);
  }
  if (const auto thickness = polygon.find("thickness_m"); thickness != polygon.end()) {
    if (!thickness->is_number()) return text.TypeError(AppendKey(path, "thickness_m"), "a number", *thickness);
    roi->thickness_m = thickness->get<double>();
  }
  roi->kind = roi::ManualRoi3d::Kind::kPolygon;
  return absl::OkStatus();
}

absl::StatusOr<roi::ManualRoi3d> ParseManualRoi(const JsonText& text, const json& entry, const JsonKeyPath& path) {
  if (!entry.is_object()) return text.TypeError(path, "an object", entry);
  A3D_ASSIGN_OR_RETURN(const json* id, Member(text, entry, path, "id"));
  if (!id->is_number_integer() || id->get<int64_t>() <= 0) {
    return text.TypeError(AppendKey(path, "id"), "a positive ROI id", *id);
  }
  roi::ManualRoi3d roi;
  roi.roi_id = id->get<int>();
  roi.name = absl::StrCat(text.source_name(), " rois", path.back(), " (id ", roi.roi_id, ")");
  int kinds = 0;
  for (const char* key : {"faces", "box", "polygon"}) kinds += entry.contains(key);
  if (kinds != 1) return text.Error(path, "needs exactly one of 'faces', 'box' and 'polygon'");
  if (entry.contains("faces")) A3D_RETURN_IF_ERROR(ParseFaces(text, entry["faces"], AppendKey(path, "faces"), &roi));
  if (entry.contains("box")) A3D_RETURN_IF_ERROR(ParseBox(text, entry["box"], AppendKey(path, "box"), &roi));
  if (entry.contains("polygon")) {
    A3D_RETURN_IF_ERROR(ParsePolygon(text, entry["polygon"], AppendKey(path, "polygon"), &roi));
  }
  return roi;
}

json Point(const Eigen::Vector3d& p) { return json::array({p.x(), p.y(), p.z()}); }

}  // namespace

absl::StatusOr<std::vector<roi::ManualRoi3d>> ReadRois3dJson(const std::filesystem::path& path) {
  A3D_ASSIGN_OR_RETURN(const std::string content, ReadFileToString(path));
  A3D_ASSIGN_OR_RETURN(const JsonText text, JsonText::Parse(content, path.string()));
  if (!text.root().is_object() || !text.root().contains("rois")) {
    return text.Error({}, "missing key 'rois' in the top-level object");
  }
  const json& rois = text.root()["rois"];
  if (!rois.is_array()) return text.TypeError({"rois"}, "an array", rois);
  std::vector<roi::ManualRoi3d> result;
  for (size_t i = 0; i < rois.size(); ++i) {
    A3D_ASSIGN_OR_RETURN(roi::ManualRoi3d roi, ParseManualRoi(text, rois[i], {"rois", absl::StrCat("[", i, "]")}));
    result.push_back(std::move(roi));
  }
  return result;
}

absl::StatusOr<std::map<int, std::string>> ReadRoiNames(const std::filesystem::path& path) {
  A3D_ASSIGN_OR_RETURN(const std::vector<RoiDefinition> definitions, ReadRoisJson(path));
  std::map<int, std::string> names;
  std::set<std::string> seen;
  for (size_t i = 0; i < definitions.size(); ++i) {
    const RoiDefinition& roi = definitions[i];
    const std::string where = absl::StrCat(path.string(), ": rois[", i, "]");
    if (roi.id <= 0) return absl::InvalidArgumentError(absl::StrCat(where, ": 'id' must be positive, got ", roi.id));
    if (roi.name.empty()) return absl::InvalidArgumentError(absl::StrCat(where, ": 'name' must be a non-empty string"));
    if (names.count(roi.id))
      return absl::InvalidArgumentError(absl::StrCat(where, ": id ", roi.id, " is listed twice"));
    if (!seen.insert(roi.name).second) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": name '", roi.name, "' is listed twice"));
    }
    names[roi.id] = roi.name;
  }
  return names;
}

std::string RoiName(const std::map<int, std::string>& names, int roi_id) {
  const auto it = names.find(roi_id);
  return it != names.end() ? it->second : absl::StrCat("roi ", roi_id);
}

json RoisJson(const std::vector<roi::Roi3d>& rois, const std::map<int, std::string>& names) {
  json entries = json::array();
  for (const roi::Roi3d& roi : rois) {
    json components = json::array();
    for (const roi::RoiComponent& component : roi.components) {
      components.push_back({{"faces", component.faces},
                            {"area_m2", component.area_m2},
                            {"centroid_m", Point(component.centroid_world)}});
    }
    entries.push_back({{"id", roi.roi_id},
                       {"name", RoiName(names, roi.roi_id)},
                       {"faces", roi.faces},
                       {"area_m2", roi.area_m2},
                       {"centroid_m", Point(roi.centroid_world)},
                       {"components", components}});
  }
  return {{"rois", entries}};
}

}  // namespace a3d::workers

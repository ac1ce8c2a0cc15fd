#include "server/service/roi_files.h"

#include <cmath>
#include <map>
#include <set>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "core/util/delimited_text.h"
#include "core/util/status.h"

namespace a3d::server {

namespace {

using json = nlohmann::json;

absl::StatusOr<json> ParseJsonObject(std::string_view text, std::string_view source) {
  json parsed = json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  if (parsed.is_discarded()) return absl::InvalidArgumentError(absl::StrCat(ToAbsl(source), ": not valid JSON"));
  if (!parsed.is_object()) return absl::InvalidArgumentError(absl::StrCat(ToAbsl(source), ": not a JSON object"));
  return parsed;
}

// The "rois" array of a rois file.
absl::StatusOr<const json*> RoisArray(const json& file, std::string_view source) {
  const auto it = file.find("rois");
  if (it == file.end() || !it->is_array()) {
    return absl::InvalidArgumentError(absl::StrCat(ToAbsl(source), ": want {\"rois\": [...]}, an array under key 'rois'"));
  }
  return &*it;
}

// An integer member (JSON integers, or doubles that are whole numbers).
absl::StatusOr<int64_t> IntMember(const json& object, const char* key, const std::string& where) {
  const auto it = object.find(key);
  if (it == object.end()) return absl::InvalidArgumentError(absl::StrCat(where, ": '", key, "' is missing"));
  if (it->is_number_integer()) return it->get<int64_t>();
  if (it->is_number_float()) {
    const double value = it->get<double>();
    if (std::isfinite(value) && value == std::floor(value) && std::abs(value) < 9e15) return static_cast<int64_t>(value);
  }
  return absl::InvalidArgumentError(absl::StrCat(where, ": '", key, "' must be an integer, got ", it->dump()));
}

absl::StatusOr<double> NumberMember(const json& object, const char* key, const std::string& where) {
  const auto it = object.find(key);
  if (it == object.end()) return absl::InvalidArgumentError(absl::StrCat(where, ": '", key, "' is missing"));
  if (!it->is_number() || !std::isfinite(it->get<double>())) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": '", key, "' must be a finite number, got ", it->dump()));
  }
  return it->get<double>();
}

absl::Status CentroidMember(const json& object, const std::string& where, google::protobuf::RepeatedField<double>* out) {
  const auto it = object.find("centroid_m");
  if (it == object.end()) return absl::InvalidArgumentError(absl::StrCat(where, ": 'centroid_m' is missing"));
  if (!it->is_array() || it->size() != 3) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": 'centroid_m' must be [x, y, z], got ", it->dump()));
  }
  for (const json& value : *it) {
    if (!value.is_number() || !std::isfinite(value.get<double>())) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": 'centroid_m' must hold finite numbers, got ", it->dump()));
    }
    out->Add(value.get<double>());
  }
  return absl::OkStatus();
}

// Why `path` is not a relative '/' path inside the folder; empty when it is fine.
std::string ImagePathProblem(const std::string& path) {
  if (path.empty()) return "is empty";
  if (path.front() == '/') return "is absolute (want a path relative to the definitions' folder)";
  if (path.find('\\') != std::string::npos) return "contains a backslash (separators are '/')";
  if (path == kRoiDefinitionsFile) return "is the definitions file itself";
  for (const absl::string_view component : absl::StrSplit(path, '/')) {
    if (component.empty() || component == "." || component == "..") {
      return absl::StrCat("has a '", component, "' component (want a path inside the definitions' folder)");
    }
  }
  return "";
}

}  // namespace

std::string RoiLabel(const pb::Roi& roi) {
  return roi.name().empty() ? absl::StrCat("ROI ", roi.id().value())
                            : absl::StrCat("ROI ", roi.id().value(), " ('", roi.name(), "')");
}

absl::StatusOr<std::vector<pb::Roi>> ParseRoiDefinitionsJson(std::string_view text, std::string_view source) {
  A3D_ASSIGN_OR_RETURN(const json file, ParseJsonObject(text, source));
  A3D_ASSIGN_OR_RETURN(const json* entries, RoisArray(file, source));
  std::vector<pb::Roi> rois;
  for (size_t i = 0; i < entries->size(); ++i) {
    const json& entry = (*entries)[i];
    std::string where = absl::StrCat(ToAbsl(source), ": rois[", i, "]");
    if (!entry.is_object()) return absl::InvalidArgumentError(absl::StrCat(where, ": not a JSON object"));
    pb::Roi roi;
    A3D_ASSIGN_OR_RETURN(const int64_t id, IntMember(entry, "id", where));
    roi.mutable_id()->set_value(id);
    where = absl::StrCat(ToAbsl(source), ": ROI ", id);
    const auto name = entry.find("name");
    if (name == entry.end() || !name->is_string()) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": 'name' must be a string"));
    }
    roi.set_name(name->get<std::string>());
    where = absl::StrCat(ToAbsl(source), ": ", RoiLabel(roi));
    const auto parts = entry.find("parts");
    if (parts == entry.end() || !parts->is_array()) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": 'parts' must be an array of {\"part\", \"image\"}"));
    }
    for (size_t k = 0; k < parts->size(); ++k) {
      const json& part = (*parts)[k];
      const std::string part_where = absl::StrCat(where, ": parts[", k, "]");
      if (!part.is_object()) return absl::InvalidArgumentError(absl::StrCat(part_where, ": not a JSON object"));
      A3D_ASSIGN_OR_RETURN(const int64_t number, IntMember(part, "part", part_where));
      if (number < 0 || number > 1'000'000) {
        return absl::InvalidArgumentError(absl::StrCat(part_where, ": 'part' must be in [0, 1000000], got ", number));
      }
      const auto image = part.find("image");
      if (image == part.end() || !image->is_string()) {
        return absl::InvalidArgumentError(absl::StrCat(part_where, ": 'image' must be a string (the image's path)"));
      }
      pb::RoiPart* stored = roi.add_parts();
      stored->set_part(static_cast<int32_t>(number));
      stored->set_image(image->get<std::string>());
    }
    rois.push_back(std::move(roi));
  }
  A3D_RETURN_IF_ERROR(ValidateRoiSet(rois, source));
  return rois;
}

absl::Status ValidateRoiSet(const std::vector<pb::Roi>& rois, std::string_view source) {
  std::set<int64_t> ids;
  std::map<std::string, int64_t> names;
  for (const pb::Roi& roi : rois) {
    const int64_t id = roi.id().value();
    const std::string where = absl::StrCat(ToAbsl(source), ": ", RoiLabel(roi));
    if (id <= 0) return absl::InvalidArgumentError(absl::StrCat(where, ": the id must be a positive integer"));
    if (!ids.insert(id).second) return absl::InvalidArgumentError(absl::StrCat(where, ": id ", id, " is used twice"));
    if (roi.name().empty()) return absl::InvalidArgumentError(absl::StrCat(where, ": the name is empty"));
    if (roi.name().size() > 200) return absl::InvalidArgumentError(absl::StrCat(where, ": the name is longer than 200 characters"));
    for (const unsigned char c : roi.name()) {
      if (c < 0x20) return absl::InvalidArgumentError(absl::StrCat(where, ": the name contains a control character"));
    }
    if (const auto [it, inserted] = names.emplace(roi.name(), id); !inserted) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": the name '", roi.name(), "' is also ROI ", it->second, "'s"));
    }
    if (roi.parts().empty()) return absl::InvalidArgumentError(absl::StrCat(where, ": no parts (want at least one image)"));
    std::set<int32_t> parts;
    for (const pb::RoiPart& part : roi.parts()) {
      const std::string part_where = absl::StrCat(where, " part ", part.part());
      if (part.part() < 0) return absl::InvalidArgumentError(absl::StrCat(part_where, ": the part number must be >= 0"));
      if (!parts.insert(part.part()).second) {
        return absl::InvalidArgumentError(absl::StrCat(part_where, ": part ", part.part(), " is listed twice"));
      }
      const std::string problem = ImagePathProblem(part.image());
      if (!problem.empty()) {
        return absl::InvalidArgumentError(absl::StrCat(part_where, ": image '", part.image(), "' ", problem));
      }
    }
  }
  return absl::OkStatus();
}

std::string RoiDefinitionsJson(const std::vector<pb::Roi>& rois) {
  std::vector<const pb::Roi*> sorted;
  for (const pb::Roi& roi : rois) sorted.push_back(&roi);
  std::sort(sorted.begin(), sorted.end(), [](const pb::Roi* a, const pb::Roi* b) { return a->id().value() < b->id().value(); });
  json entries = json::array();
  for (const pb::Roi* roi : sorted) {
    std::vector<const pb::RoiPart*> parts;
    for (const pb::RoiPart& part : roi->parts()) parts.push_back(&part);
    std::sort(parts.begin(), parts.end(), [](const pb::RoiPart* a, const pb::RoiPart* b) { return a->part() < b->part(); });
    json part_entries = json::array();
    for (const pb::RoiPart* part : parts) part_entries.push_back({{"part", part->part()}, {"image", part->image()}});
    entries.push_back({{"id", roi->id().value()}, {"name", roi->name()}, {"parts", std::move(part_entries)}});
  }
  return json{{"rois", std::move(entries)}}.dump(2) + "\n";
}

absl::StatusOr<std::vector<pb::ModelRoi>> ParseModelRoisJson(std::string_view text, std::string_view source) {
  A3D_ASSIGN_OR_RETURN(const json file, ParseJsonObject(text, source));
  A3D_ASSIGN_OR_RETURN(const json* entries, RoisArray(file, source));
  std::vector<pb::ModelRoi> rois;
  std::set<int64_t> ids;
  for (size_t i = 0; i < entries->size(); ++i) {
    const json& entry = (*entries)[i];
    std::string where = absl::StrCat(ToAbsl(source), ": rois[", i, "]");
    if (!entry.is_object()) return absl::InvalidArgumentError(absl::StrCat(where, ": not a JSON object"));
    pb::ModelRoi roi;
    A3D_ASSIGN_OR_RETURN(const int64_t id, IntMember(entry, "id", where));
    where = absl::StrCat(ToAbsl(source), ": ROI ", id);
    if (id <= 0) return absl::InvalidArgumentError(absl::StrCat(where, ": the id must be a positive integer"));
    if (!ids.insert(id).second) return absl::InvalidArgumentError(absl::StrCat(where, ": id ", id, " is listed twice"));
    roi.mutable_id()->set_value(id);
    if (const auto name = entry.find("name"); name != entry.end() && name->is_string()) roi.set_name(name->get<std::string>());
    A3D_ASSIGN_OR_RETURN(const int64_t faces, IntMember(entry, "faces", where));
    if (faces < 0) return absl::InvalidArgumentError(absl::StrCat(where, ": 'faces' must be >= 0"));
    roi.set_faces(faces);
    A3D_ASSIGN_OR_RETURN(const double area, NumberMember(entry, "area_m2", where));
    roi.set_area_m2(area);
    A3D_RETURN_IF_ERROR(CentroidMember(entry, where, roi.mutable_centroid_m()));
    if (const auto components = entry.find("components"); components != entry.end()) {
      if (!components->is_array()) return absl::InvalidArgumentError(absl::StrCat(where, ": 'components' must be an array"));
      for (size_t k = 0; k < components->size(); ++k) {
        const json& component = (*components)[k];
        const std::string component_where = absl::StrCat(where, ": components[", k, "]");
        if (!component.is_object()) return absl::InvalidArgumentError(absl::StrCat(component_where, ": not a JSON object"));
        pb::RoiComponent* stored = roi.add_components();
        A3D_ASSIGN_OR_RETURN(const int64_t component_faces, IntMember(component, "faces", component_where));
        stored->set_faces(component_faces);
        A3D_ASSIGN_OR_RETURN(const double component_area, NumberMember(component, "area_m2", component_where));
        stored->set_area_m2(component_area);
        A3D_RETURN_IF_ERROR(CentroidMember(component, component_where, stored->mutable_centroid_m()));
      }
    }
    rois.push_back(std::move(roi));
  }
  std::sort(rois.begin(), rois.end(), [](const pb::ModelRoi& a, const pb::ModelRoi& b) { return a.id().value() < b.id().value(); });
  return rois;
}

absl::StatusOr<std::string> RemoveRoiFromModelRoisJson(std::string_view text, int64_t roi_id) {
  A3D_ASSIGN_OR_RETURN(json file, ParseJsonObject(text, "rois.json"));
  A3D_RETURN_IF_ERROR(RoisArray(file, "rois.json").status());
  json kept = json::array();
  for (const json& entry : file["rois"]) {
    if (!(entry.is_object() && entry.contains("id") && entry["id"].is_number() && entry["id"].get<double>() == roi_id)) {
      kept.push_back(entry);
    }
  }
  file["rois"] = std::move(kept);
  return file.dump(2) + "\n";
}

namespace {

absl::Status PointMember(const json& object, const char* key, const std::string& where) {
  const auto it = object.find(key);
  if (it == object.end() || !it->is_array() || it->size() != 3) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": '", key, "' must be a point [x, y, z] in metres"));
  }
  for (const json& value : *it) {
    if (!value.is_number() || !std::isfinite(value.get<double>())) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": '", key, "' must hold finite numbers, got ", it->dump()));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckManualShape(const json& entry, const std::string& where) {
  const int shapes = static_cast<int>(entry.contains("faces")) + static_cast<int>(entry.contains("box")) +
                     static_cast<int>(entry.contains("polygon"));
  if (shapes != 1) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": want exactly one of 'faces', 'box', 'polygon'"));
  }
  if (entry.contains("faces")) {
    const json& faces = entry["faces"];
    if (!faces.is_array() || faces.empty()) return absl::InvalidArgumentError(absl::StrCat(where, ": 'faces' must be a non-empty array"));
    for (const json& face : faces) {
      if (!face.is_number_integer() || face.get<int64_t>() < 0) {
        return absl::InvalidArgumentError(absl::StrCat(where, ": 'faces' must hold face ids (integers >= 0), got ", face.dump()));
      }
    }
  } else if (entry.contains("box")) {
    const json& box = entry["box"];
    if (!box.is_object()) return absl::InvalidArgumentError(absl::StrCat(where, ": 'box' must be {\"min_m\", \"max_m\"}"));
    A3D_RETURN_IF_ERROR(PointMember(box, "min_m", where + ".box"));
    A3D_RETURN_IF_ERROR(PointMember(box, "max_m", where + ".box"));
    for (int k = 0; k < 3; ++k) {
      if (box["min_m"][k].get<double>() > box["max_m"][k].get<double>()) {
        return absl::InvalidArgumentError(absl::StrCat(where, ": the box is inverted (min_m > max_m)"));
      }
    }
  } else {
    const json& polygon = entry["polygon"];
    if (!polygon.is_object() || !polygon.contains("vertices_m") || !polygon["vertices_m"].is_array() ||
        polygon["vertices_m"].size() < 3) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": 'polygon' must have 'vertices_m', at least 3 points"));
    }
    for (const json& vertex : polygon["vertices_m"]) {
      A3D_RETURN_IF_ERROR(PointMember(json{{"vertex", vertex}}, "vertex", where + ".polygon.vertices_m"));
    }
    if (polygon.contains("thickness_m") &&
        (!polygon["thickness_m"].is_number() || !(polygon["thickness_m"].get<double>() > 0))) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": 'thickness_m' must be a positive number"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::vector<int64_t>> ParseManualRois3dJson(std::string_view text, std::string_view source) {
  A3D_ASSIGN_OR_RETURN(const json file, ParseJsonObject(text, source));
  A3D_ASSIGN_OR_RETURN(const json* entries, RoisArray(file, source));
  if (entries->empty()) return absl::InvalidArgumentError(absl::StrCat(ToAbsl(source), ": no ROIs"));
  std::set<int64_t> ids;
  for (size_t i = 0; i < entries->size(); ++i) {
    const json& entry = (*entries)[i];
    std::string where = absl::StrCat(ToAbsl(source), ": rois[", i, "]");
    if (!entry.is_object()) return absl::InvalidArgumentError(absl::StrCat(where, ": not a JSON object"));
    A3D_ASSIGN_OR_RETURN(const int64_t id, IntMember(entry, "id", where));
    where = absl::StrCat(where, " (id ", id, ")");
    if (id <= 0) return absl::InvalidArgumentError(absl::StrCat(where, ": the id must be a positive integer"));
    A3D_RETURN_IF_ERROR(CheckManualShape(entry, where));
    ids.insert(id);
  }
  return std::vector<int64_t>(ids.begin(), ids.end());
}

absl::StatusOr<std::map<int64_t, int64_t>> ParseRoiFacesCsv(std::string_view text, std::string_view source) {
  DelimitedTextOptions options;
  options.delimiter = ',';
  A3D_ASSIGN_OR_RETURN(const DelimitedTable table, DelimitedTable::Parse(text, std::string(source), options));
  A3D_ASSIGN_OR_RETURN(const int face_column, table.RequireColumn("face_id"));
  A3D_ASSIGN_OR_RETURN(const int roi_column, table.RequireColumn("roi_id"));
  std::set<int64_t> faces;
  std::map<int64_t, int64_t> faces_per_roi;
  for (const DelimitedTable::Row& row : table.rows()) {
    A3D_ASSIGN_OR_RETURN(const int64_t face, table.GetInt(row, face_column));
    A3D_ASSIGN_OR_RETURN(const int64_t roi, table.GetInt(row, roi_column));
    if (face < 0) return absl::InvalidArgumentError(absl::StrCat(table.Where(row), ": face_id ", face, " is negative"));
    if (roi <= 0) return absl::InvalidArgumentError(absl::StrCat(table.Where(row), ": roi_id ", roi, " is not positive"));
    if (!faces.insert(face).second) {
      return absl::InvalidArgumentError(absl::StrCat(table.Where(row), ": face ", face, " is labelled twice"));
    }
    ++faces_per_roi[roi];
  }
  return faces_per_roi;
}

absl::StatusOr<std::string> RemoveRoiFromRoiFacesCsv(std::string_view text, int64_t roi_id) {
  DelimitedTextOptions options;
  options.delimiter = ',';
  A3D_ASSIGN_OR_RETURN(const DelimitedTable table, DelimitedTable::Parse(text, "roi_faces.csv", options));
  A3D_ASSIGN_OR_RETURN(const int face_column, table.RequireColumn("face_id"));
  A3D_ASSIGN_OR_RETURN(const int roi_column, table.RequireColumn("roi_id"));
  std::string out = "face_id,roi_id\n";
  for (const DelimitedTable::Row& row : table.rows()) {
    A3D_ASSIGN_OR_RETURN(const int64_t face, table.GetInt(row, face_column));
    A3D_ASSIGN_OR_RETURN(const int64_t roi, table.GetInt(row, roi_column));
    if (roi != roi_id) absl::StrAppend(&out, face, ",", roi, "\n");
  }
  return out;
}

absl::StatusOr<pb::ScanRoiPolygons> ParseRoiPolygonsCsv(std::string_view text, std::string_view source) {
  DelimitedTextOptions options;
  options.delimiter = ',';
  A3D_ASSIGN_OR_RETURN(const DelimitedTable table, DelimitedTable::Parse(text, std::string(source), options));
  A3D_ASSIGN_OR_RETURN(const int frame_column, table.RequireColumn("frame_index"));
  A3D_ASSIGN_OR_RETURN(const int timestamp_column, table.RequireColumn("timestamp_ns"));
  A3D_ASSIGN_OR_RETURN(const int roi_column, table.RequireColumn("roi_id"));
  A3D_ASSIGN_OR_RETURN(const int polygon_column, table.RequireColumn("polygon_px"));
  const std::optional<int> part_column = table.FindColumn("part");
  const std::optional<int> score_column = table.FindColumn("score");
  const std::optional<int> inliers_column = table.FindColumn("inliers");
  std::set<int64_t> frames, rois;
  for (const DelimitedTable::Row& row : table.rows()) {
    A3D_ASSIGN_OR_RETURN(const int64_t frame, table.GetInt(row, frame_column));
    if (frame < 0) return absl::InvalidArgumentError(absl::StrCat(table.Where(row), ": frame_index ", frame, " is negative"));
    A3D_RETURN_IF_ERROR(table.GetInt(row, timestamp_column).status());
    A3D_ASSIGN_OR_RETURN(const int64_t roi, table.GetInt(row, roi_column));
    if (roi <= 0) return absl::InvalidArgumentError(absl::StrCat(table.Where(row), ": roi_id ", roi, " is not positive"));
    if (part_column) {
      A3D_ASSIGN_OR_RETURN(const int64_t part, table.GetInt(row, *part_column));
      if (part < 0) return absl::InvalidArgumentError(absl::StrCat(table.Where(row), ": part ", part, " is negative"));
    }
    if (score_column) A3D_RETURN_IF_ERROR(table.GetDouble(row, *score_column).status());
    if (inliers_column) A3D_RETURN_IF_ERROR(table.GetInt(row, *inliers_column).status());
    A3D_ASSIGN_OR_RETURN(const std::string_view polygon, table.GetString(row, polygon_column));
    std::vector<std::string> numbers = absl::StrSplit(ToAbsl(polygon), ' ', absl::SkipEmpty());
    if (numbers.size() < 6 || numbers.size() % 2 != 0) {
      return absl::InvalidArgumentError(absl::StrCat(table.Where(row), ": polygon_px has ", numbers.size(),
                                                     " numbers; want \"x1 y1 x2 y2 x3 y3 ...\" (at least 3 points)"));
    }
    for (const std::string& number : numbers) {
      const std::optional<double> value = ParseDouble(number);
      if (!value || !std::isfinite(*value)) {
        return absl::InvalidArgumentError(absl::StrCat(table.Where(row), ": polygon_px: '", number, "' is not a finite number"));
      }
    }
    frames.insert(frame);
    rois.insert(roi);
  }
  if (table.rows().empty()) return absl::InvalidArgumentError(absl::StrCat(ToAbsl(source), ": no polygons (only a header)"));
  pb::ScanRoiPolygons polygons;
  polygons.set_polygons(static_cast<int64_t>(table.rows().size()));
  polygons.set_frames(static_cast<int64_t>(frames.size()));
  for (const int64_t roi : rois) polygons.add_roi_ids()->set_value(roi);
  return polygons;
}

}  // namespace a3d::server

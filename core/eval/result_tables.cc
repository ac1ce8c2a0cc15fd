#include "core/eval/result_tables.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "core/eval/json_text.h"
#include "core/scan/scan_text.h"
#include "core/util/delimited_text.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d {
namespace {

using Row = DelimitedTable::Row;

absl::StatusOr<DelimitedTable> ReadCsv(const std::filesystem::path& path) {
  DelimitedTextOptions options;
  options.delimiter = ',';
  return DelimitedTable::Read(path, options);
}

template <size_t N>
absl::StatusOr<std::array<int, N>> RequireColumns(const DelimitedTable& table,
                                                  const std::array<std::string_view, N>& names) {
  std::array<int, N> columns;
  for (size_t i = 0; i < N; ++i) {
    A3D_ASSIGN_OR_RETURN(columns[i], table.RequireColumn(names[i]));
  }
  return columns;
}

absl::StatusOr<int> GetId(const DelimitedTable& table, const Row& row, int column) {
  A3D_ASSIGN_OR_RETURN(const int64_t value, table.GetInt(row, column));
  if (value < std::numeric_limits<int>::min() || value > std::numeric_limits<int>::max()) {
    return absl::InvalidArgumentError(absl::StrCat(table.Where(row), ": column '",
                                                   table.columns()[column], "': ", value,
                                                   " is out of range"));
  }
  return static_cast<int>(value);
}

absl::StatusOr<Eigen::Vector3d> GetPoint(const DelimitedTable& table, const Row& row,
                                         const int* columns) {
  Eigen::Vector3d point;
  for (int k = 0; k < 3; ++k) {
    A3D_ASSIGN_OR_RETURN(point[k], table.GetDouble(row, columns[k]));
  }
  return point;
}

// Three coordinate columns that are all empty (nullopt) or all numbers.
absl::StatusOr<std::optional<Eigen::Vector3d>> GetOptionalPoint(const DelimitedTable& table,
                                                                const Row& row,
                                                                const int* columns) {
  int empty = 0;
  for (int k = 0; k < 3; ++k) empty += row.fields[columns[k]].empty() ? 1 : 0;
  if (empty == 3) return std::nullopt;
  if (empty != 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        table.Where(row), ": columns '", table.columns()[columns[0]], "', '",
        table.columns()[columns[1]], "', '", table.columns()[columns[2]],
        "' must be all empty (no hit) or all numbers"));
  }
  A3D_ASSIGN_OR_RETURN(const Eigen::Vector3d point, GetPoint(table, row, columns));
  return point;
}

std::string FormatOptionalPoint(const std::optional<Eigen::Vector3d>& point) {
  if (!point) return ",,";
  return absl::StrCat(FormatDoubleExact(point->x()), ",", FormatDoubleExact(point->y()), ",",
                      FormatDoubleExact(point->z()));
}

absl::StatusOr<GazeTruthSample> ParseGazeTruthRow(const DelimitedTable& table, const Row& row,
                                                  const std::array<int, 12>& c) {
  GazeTruthSample sample;
  A3D_ASSIGN_OR_RETURN(sample.timestamp_ns, table.GetInt(row, c[0]));
  A3D_ASSIGN_OR_RETURN(const std::string_view event, table.GetString(row, c[1]));
  const std::optional<GazeEventType> type = ParseGazeEventType(event);
  if (!type) {
    return absl::InvalidArgumentError(absl::StrCat(
        table.Where(row), ": column 'event': '", ToAbsl(event),
        "' is not one of fixation, saccade, pursuit, blink"));
  }
  sample.event = *type;
  A3D_ASSIGN_OR_RETURN(sample.gaze_px.x(), table.GetDouble(row, c[2]));
  A3D_ASSIGN_OR_RETURN(sample.gaze_px.y(), table.GetDouble(row, c[3]));
  A3D_ASSIGN_OR_RETURN(sample.p_eye_world, GetPoint(table, row, &c[4]));
  A3D_ASSIGN_OR_RETURN(sample.p_hit_world, GetOptionalPoint(table, row, &c[7]));
  A3D_ASSIGN_OR_RETURN(sample.face_id, GetId(table, row, c[10]));
  A3D_ASSIGN_OR_RETURN(sample.roi_id, GetId(table, row, c[11]));
  return sample;
}

}  // namespace

absl::StatusOr<std::vector<GazeTruthSample>> ReadGazeTruthCsv(const std::filesystem::path& path) {
  A3D_ASSIGN_OR_RETURN(const DelimitedTable table, ReadCsv(path));
  A3D_ASSIGN_OR_RETURN(
      const auto columns,
      RequireColumns<12>(table, {"timestamp_ns", "event", "gaze_x_px", "gaze_y_px", "eye_x_m",
                                 "eye_y_m", "eye_z_m", "point_x_m", "point_y_m", "point_z_m",
                                 "face_id", "roi_id"}));
  std::vector<GazeTruthSample> samples;
  samples.reserve(table.rows().size());
  for (const Row& row : table.rows()) {
    A3D_ASSIGN_OR_RETURN(GazeTruthSample sample, ParseGazeTruthRow(table, row, columns));
    samples.push_back(std::move(sample));
  }
  return samples;
}

absl::StatusOr<std::vector<GazeHit>> ReadGazeHitsCsv(const std::filesystem::path& path) {
  A3D_ASSIGN_OR_RETURN(const DelimitedTable table, ReadCsv(path));
  A3D_ASSIGN_OR_RETURN(const auto c,
                       RequireColumns<6>(table, {"timestamp_ns", "point_x_m", "point_y_m",
                                                 "point_z_m", "face_id", "roi_id"}));
  std::vector<GazeHit> hits;
  hits.reserve(table.rows().size());
  for (const Row& row : table.rows()) {
    GazeHit hit;
    A3D_ASSIGN_OR_RETURN(hit.timestamp_ns, table.GetInt(row, c[0]));
    A3D_ASSIGN_OR_RETURN(hit.p_hit_world, GetOptionalPoint(table, row, &c[1]));
    A3D_ASSIGN_OR_RETURN(hit.face_id, GetId(table, row, c[4]));
    A3D_ASSIGN_OR_RETURN(hit.roi_id, GetId(table, row, c[5]));
    hits.push_back(hit);
  }
  return hits;
}

absl::StatusOr<std::vector<FixationInterval>> ReadFixationsCsv(const std::filesystem::path& path) {
  A3D_ASSIGN_OR_RETURN(const DelimitedTable table, ReadCsv(path));
  A3D_ASSIGN_OR_RETURN(const auto c, RequireColumns<2>(table, {"start_ns", "end_ns"}));
  std::vector<FixationInterval> fixations;
  fixations.reserve(table.rows().size());
  for (const Row& row : table.rows()) {
    FixationInterval fixation;
    A3D_ASSIGN_OR_RETURN(fixation.start_ns, table.GetInt(row, c[0]));
    A3D_ASSIGN_OR_RETURN(fixation.end_ns, table.GetInt(row, c[1]));
    if (fixation.end_ns < fixation.start_ns) {
      return absl::InvalidArgumentError(absl::StrCat(table.Where(row), ": column 'end_ns': ", fixation.end_ns,
                                                     " is before start_ns ", fixation.start_ns));
    }
    if (!fixations.empty() && fixation.start_ns < fixations.back().start_ns) {
      return absl::InvalidArgumentError(absl::StrCat(table.Where(row), ": column 'start_ns': ", fixation.start_ns,
                                                     " is before the previous row's (rows must be in time order)"));
    }
    fixations.push_back(fixation);
  }
  return fixations;
}

std::optional<Polygon2d> ParsePolygonPx(std::string_view text) {
  std::vector<double> numbers;
  for (absl::string_view part : absl::StrSplit(ToAbsl(text), ' ', absl::SkipEmpty())) {
    const std::optional<double> value = ParseDouble(ToStd(part));
    if (!value || !std::isfinite(*value)) return std::nullopt;
    numbers.push_back(*value);
  }
  if (numbers.size() < 6 || numbers.size() % 2 != 0) return std::nullopt;
  Polygon2d polygon;
  for (size_t i = 0; i < numbers.size(); i += 2) polygon.emplace_back(numbers[i], numbers[i + 1]);
  return polygon;
}

absl::StatusOr<std::vector<RoiPolygon>> ReadRoiPolygonsCsv(const std::filesystem::path& path) {
  A3D_ASSIGN_OR_RETURN(const DelimitedTable table, ReadCsv(path));
  A3D_ASSIGN_OR_RETURN(const auto c, RequireColumns<4>(table, {"frame_index", "timestamp_ns",
                                                                "roi_id", "polygon_px"}));
  std::vector<RoiPolygon> polygons;
  polygons.reserve(table.rows().size());
  for (const Row& row : table.rows()) {
    RoiPolygon polygon;
    A3D_ASSIGN_OR_RETURN(polygon.frame_index, table.GetInt(row, c[0]));
    A3D_ASSIGN_OR_RETURN(polygon.timestamp_ns, table.GetInt(row, c[1]));
    A3D_ASSIGN_OR_RETURN(polygon.roi_id, GetId(table, row, c[2]));
    A3D_ASSIGN_OR_RETURN(const std::string_view text, table.GetString(row, c[3]));
    std::optional<Polygon2d> vertices = ParsePolygonPx(text);
    if (!vertices) {
      return absl::InvalidArgumentError(absl::StrCat(
          table.Where(row), ": column 'polygon_px': expected 'x1 y1 x2 y2 ...' with at least 3 "
          "vertices, found '", ToAbsl(text), "'"));
    }
    polygon.polygon_px = std::move(*vertices);
    polygons.push_back(std::move(polygon));
  }
  return polygons;
}

absl::StatusOr<std::vector<FaceRoiLabel>> ReadFaceRoiCsv(const std::filesystem::path& path,
                                                         int64_t face_count) {
  A3D_ASSIGN_OR_RETURN(const DelimitedTable table, ReadCsv(path));
  A3D_ASSIGN_OR_RETURN(const auto c, RequireColumns<2>(table, {"face_id", "roi_id"}));
  std::vector<FaceRoiLabel> labels;
  labels.reserve(table.rows().size());
  for (const Row& row : table.rows()) {
    FaceRoiLabel label;
    A3D_ASSIGN_OR_RETURN(label.face_id, GetId(table, row, c[0]));
    A3D_ASSIGN_OR_RETURN(label.roi_id, GetId(table, row, c[1]));
    if (label.face_id < 0 || (face_count >= 0 && label.face_id >= face_count)) {
      return absl::InvalidArgumentError(absl::StrCat(
          table.Where(row), ": column 'face_id': ", label.face_id, " is not a face of the mesh (",
          face_count >= 0 ? absl::StrCat(face_count, " faces") : "ids start at 0", ")"));
    }
    labels.push_back(label);
  }
  return labels;
}

absl::Status WriteGazeHitsCsv(const std::vector<GazeHit>& hits, const std::filesystem::path& path) {
  std::string text = "timestamp_ns,point_x_m,point_y_m,point_z_m,face_id,roi_id\n";
  for (const GazeHit& hit : hits) {
    absl::StrAppend(&text, hit.timestamp_ns, ",", FormatOptionalPoint(hit.p_hit_world), ",",
                    hit.face_id, ",", hit.roi_id, "\n");
  }
  return WriteFileAtomically(path, text);
}

absl::Status WriteFixationsCsv(const std::vector<FixationInterval>& fixations, const std::filesystem::path& path) {
  std::string text = "start_ns,end_ns,duration_ms,samples,point_x_m,point_y_m,point_z_m,face_id,roi_id,dispersion_deg\n";
  for (const FixationInterval& fixation : fixations) {
    absl::StrAppend(&text, fixation.start_ns, ",", fixation.end_ns, ",",
                    FormatDoubleExact(1e-6 * static_cast<double>(fixation.end_ns - fixation.start_ns)), ",,,,,-1,-1,\n");
  }
  return WriteFileAtomically(path, text);
}

absl::Status WriteFaceRoiCsv(const std::vector<FaceRoiLabel>& labels,
                             const std::filesystem::path& path) {
  std::string text = "face_id,roi_id\n";
  for (const FaceRoiLabel& label : labels) absl::StrAppend(&text, label.face_id, ",", label.roi_id, "\n");
  return WriteFileAtomically(path, text);
}

absl::Status WriteRoiPolygonsCsv(const std::vector<RoiPolygon>& polygons, const std::filesystem::path& path) {
  std::string text = "frame_index,timestamp_ns,roi_id,polygon_px\n";
  for (const RoiPolygon& p : polygons) {
    std::string points;
    for (const Eigen::Vector2d& v : p.polygon_px)
      absl::StrAppend(&points, points.empty() ? "" : " ", absl::StrFormat("%.17g %.17g", v.x(), v.y()));
    absl::StrAppend(&text, p.frame_index, ",", p.timestamp_ns, ",", p.roi_id, ",\"", points, "\"\n");
  }
  return WriteFileAtomically(path, text);
}

// ---- rois.json ----

namespace {

absl::StatusOr<RoiDefinition> ParseRoiDefinition(const JsonText& text, const nlohmann::json& entry,
                                                  const JsonKeyPath& path) {
  if (!entry.is_object()) return text.TypeError(path, "an object", entry);
  RoiDefinition roi;
  const auto id = entry.find("id");
  if (id == entry.end()) return text.Error(path, "missing key 'id'");
  if (!id->is_number_integer()) return text.TypeError(AppendKey(path, "id"), "an integer", *id);
  roi.id = id->get<int>();
  for (auto [key, field] : {std::pair{"name", &roi.name}, std::pair{"product", &roi.product}}) {
    const auto it = entry.find(key);
    if (it == entry.end()) continue;
    if (!it->is_string()) return text.TypeError(AppendKey(path, key), "a string", *it);
    *field = it->get<std::string>();
  }
  const auto corners = entry.find("corners_world");
  if (corners == entry.end()) return roi;
  const auto is_point = [](const nlohmann::json& p) {
    return p.is_array() && p.size() == 3 && p[0].is_number() && p[1].is_number() && p[2].is_number();
  };
  if (!corners->is_array() || corners->size() != 4 ||
      !std::all_of(corners->begin(), corners->end(), is_point)) {
    return text.TypeError(AppendKey(path, "corners_world"), "4 points [x, y, z]", *corners);
  }
  for (const nlohmann::json& p : *corners) {
    roi.corners_world.emplace_back(p[0].get<double>(), p[1].get<double>(), p[2].get<double>());
  }
  return roi;
}

}  // namespace

absl::StatusOr<std::vector<RoiDefinition>> ReadRoisJson(const std::filesystem::path& path) {
  A3D_ASSIGN_OR_RETURN(const std::string content, ReadFileToString(path));
  A3D_ASSIGN_OR_RETURN(const JsonText text, JsonText::Parse(content, path.string()));
  const auto rois = text.root().find("rois");
  if (!text.root().is_object() || rois == text.root().end()) {
    return text.Error({}, "missing key 'rois' in the top-level object");
  }
  if (!rois->is_array()) return text.TypeError({"rois"}, "an array", *rois);
  std::vector<RoiDefinition> result;
  for (size_t i = 0; i < rois->size(); ++i) {
    A3D_ASSIGN_OR_RETURN(RoiDefinition roi,
                         ParseRoiDefinition(text, (*rois)[i], {"rois", absl::StrCat("[", i, "]")}));
    result.push_back(std::move(roi));
  }
  return result;
}

}  // namespace a3d

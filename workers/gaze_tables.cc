#include "workers/gaze_tables.h"

#include <cmath>
#include <string>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "absl/strings/ascii.h"
#include "core/scan/scan_text.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d::workers {
namespace {

// A number that reads back exactly, or an empty field for NaN (absent).
std::string Number(double value) { return std::isfinite(value) ? FormatDoubleExact(value) : std::string(); }

std::string Vector(const Eigen::Vector3d& v, bool present) {
  if (!present) return ",,";
  return absl::StrCat(Number(v.x()), ",", Number(v.y()), ",", Number(v.z()));
}

int RoiOfFace(const std::vector<int>& face_roi, int face) {
  return face >= 0 && face < static_cast<int>(face_roi.size()) ? face_roi[face] : -1;
}

}  // namespace

absl::Status WriteGazeHitsTable(const std::vector<GazeSample>& samples, const std::vector<gaze::GazeHit>& hits,
                                const std::vector<int>& face_roi, const std::filesystem::path& path) {
  std::string text =
      "timestamp_ns,status,gaze_x_px,gaze_y_px,point_x_m,point_y_m,point_z_m,face_id,roi_id,distance_m,"
      "origin_x_m,origin_y_m,origin_z_m,direction_x,direction_y,direction_z\n";
  text.reserve(text.size() + hits.size() * 160);
  for (size_t i = 0; i < hits.size(); ++i) {
    const gaze::GazeHit& hit = hits[i];
    const bool has_ray = !hit.direction_world.isZero();
    const bool valid_pixel = samples[i].valid && samples[i].gaze_px.allFinite();
    absl::StrAppend(&text, hit.timestamp_ns, ",", ToAbsl(gaze::GazeHitStatusName(hit.status)), ",",
                    valid_pixel ? Number(samples[i].gaze_px.x()) : "", ",",
                    valid_pixel ? Number(samples[i].gaze_px.y()) : "", ",", Vector(hit.point_world, hit.has_point()), ",",
                    hit.face, ",", RoiOfFace(face_roi, hit.face), ",", hit.has_point() ? Number(hit.distance_m) : "", ",",
                    Vector(hit.origin_world, has_ray), ",", Vector(hit.direction_world, has_ray), "\n");
  }
  return WriteFileAtomically(path, text);
}

absl::Status WriteFixationsTable(const std::vector<FixationRow>& fixations, const std::filesystem::path& path) {
  std::string text =
      "start_ns,end_ns,duration_ms,samples,point_x_m,point_y_m,point_z_m,face_id,roi_id,dispersion_deg\n";
  for (const FixationRow& row : fixations) {
    absl::StrAppend(&text, row.start_ns, ",", row.end_ns, ",",
                    Number(1e-6 * static_cast<double>(row.end_ns - row.start_ns)), ",", row.samples, ",",
                    Vector(row.point_world.value_or(Eigen::Vector3d::Zero()), row.point_world.has_value()), ",",
                    row.face_id, ",", row.roi_id, ",", Number(row.dispersion_deg), "\n");
  }
  return WriteFileAtomically(path, text);
}

absl::Status WriteSaliencyValues(const std::vector<double>& values, const std::filesystem::path& path) {
  std::string text = "vertex,value\n";
  for (size_t v = 0; v < values.size(); ++v) {
    if (values[v] != 0) absl::StrAppend(&text, v, ",", Number(values[v]), "\n");
  }
  return WriteFileAtomically(path, text);
}

absl::StatusOr<std::vector<double>> ReadSaliencyValues(const std::filesystem::path& path, size_t vertex_count) {
  A3D_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  std::vector<double> values(vertex_count, 0.0);
  const std::vector<std::string> lines = absl::StrSplit(text, '\n', absl::SkipEmpty());
  if (lines.empty() || absl::StripAsciiWhitespace(lines[0]) != "vertex,value") {
    return absl::DataLossError(absl::StrCat(path.string(), ":1: expected the header 'vertex,value'"));
  }
  for (size_t i = 1; i < lines.size(); ++i) {
    const std::vector<std::string> fields = absl::StrSplit(absl::StripAsciiWhitespace(lines[i]), ',');
    int64_t vertex = -1;
    double value = 0;
    if (fields.size() != 2 || !absl::SimpleAtoi(fields[0], &vertex) || !absl::SimpleAtod(fields[1], &value) ||
        !std::isfinite(value)) {
      return absl::DataLossError(absl::StrCat(path.string(), ":", i + 1, ": expected 'vertex,value', found '", lines[i], "'"));
    }
    if (vertex < 0 || static_cast<size_t>(vertex) >= vertex_count) {
      return absl::DataLossError(absl::StrCat(path.string(), ":", i + 1, ": vertex ", vertex, " is not a vertex of the mesh (",
                                              vertex_count, " vertices)"));
    }
    values[static_cast<size_t>(vertex)] = value;
  }
  return values;
}

}  // namespace a3d::workers

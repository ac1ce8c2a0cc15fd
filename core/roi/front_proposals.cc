#include "core/roi/front_proposals.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "core/roi/light_fit.h"
#include "core/roi/placement_appearance.h"

namespace a3d::roi {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kAngleBins = 180;  // 2 degrees
constexpr double kAngleBinRad = 2 * kPi / kAngleBins;

struct VerticalFace {
  int face = 0;
  double angle_rad = 0;  // of the horizontal normal, around up
  double offset_m = 0;   // horizontal normal . centroid
  double area_m2 = 0;
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // horizontal, unit
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
};

struct Plane {
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // horizontal, unit, towards the viewer
  double offset_m = 0;
  std::vector<int> faces;  // indices into the vertical faces
};

double AngleDistance(double a, double b) {
  double d = std::fmod(std::abs(a - b), 2 * kPi);
  return std::min(d, 2 * kPi - d);
}

int64_t BinKey(int angle_bin, int64_t offset_bin) { return offset_bin * kAngleBins + angle_bin; }

std::vector<VerticalFace> VerticalFaces(const TriangleMesh& mesh, const Eigen::Vector3d& up, const Eigen::Vector3d& e1,
                                        const Eigen::Vector3d& e2, double max_tilt_rad) {
  std::vector<VerticalFace> out;
  const double max_up_component = std::sin(max_tilt_rad);
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const Eigen::Vector3i& t = mesh.faces[f];
    const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>(), b = mesh.vertices[t[1]].cast<double>(),
                          c = mesh.vertices[t[2]].cast<double>();
    const Eigen::Vector3d cross = (b - a).cross(c - a);
    const double twice_area = cross.norm();
    if (!(twice_area > 0)) continue;
    const Eigen::Vector3d n = cross / twice_area;
    if (std::abs(n.dot(up)) > max_up_component) continue;
    VerticalFace v;
    v.face = static_cast<int>(f);
    v.normal = (n - n.dot(up) * up).normalized();
    v.angle_rad = std::atan2(v.normal.dot(e2), v.normal.dot(e1));
    v.centroid = (a + b + c) / 3;
    v.offset_m = v.normal.dot(v.centroid);
    v.area_m2 = twice_area / 2;
    out.push_back(v);
  }
  return out;
}

// The strongest peak of the (angle, offset) histogram of the faces not yet taken, refined
// on its faces; nullopt when its area is under the minimum.
std::optional<Plane> NextPlane(const std::vector<VerticalFace>& faces, const std::vector<bool>& taken,
                               const Eigen::Vector3d& e1, const Eigen::Vector3d& e2, const FrontProposalOptions& o) {
  const double offset_bin_m = 0.01;
  absl::flat_hash_map<int64_t, double> histogram;
  for (size_t i = 0; i < faces.size(); ++i) {
    if (taken[i]) continue;
    const int angle_bin = static_cast<int>(std::floor((faces[i].angle_rad + kPi) / kAngleBinRad)) % kAngleBins;
    histogram[BinKey(angle_bin, static_cast<int64_t>(std::floor(faces[i].offset_m / offset_bin_m)))] += faces[i].area_m2;
  }
  double best_area = 0;
  int best_angle_bin = 0;
  int64_t best_offset_bin = 0;
  for (const auto& [key, area] : histogram) {
    const int64_t offset_bin = key >= 0 ? key / kAngleBins : -((-key + kAngleBins - 1) / kAngleBins);
    const int angle_bin = static_cast<int>(key - offset_bin * kAngleBins);
    double sum = 0;  // the 3 x 3 neighbourhood: a plane's faces straddle bins
    for (int da = -1; da <= 1; ++da) {
      for (int dd = -1; dd <= 1; ++dd) {
        const auto it = histogram.find(BinKey((angle_bin + da + kAngleBins) % kAngleBins, offset_bin + dd));
        if (it != histogram.end()) sum += it->second;
      }
    }
    if (sum > best_area) {
      best_area = sum;
      best_angle_bin = angle_bin;
      best_offset_bin = offset_bin;
    }
  }
  if (best_area < o.min_plane_area_m2) return std::nullopt;
  const double peak_angle = (best_angle_bin + 0.5) * kAngleBinRad - kPi;
  const double peak_offset = (best_offset_bin + 0.5) * offset_bin_m;
  // Refine: the area-weighted mean normal and offset of the faces near the peak, then the
  // faces within the tolerance of that plane.
  Eigen::Vector3d normal_sum = Eigen::Vector3d::Zero();
  std::vector<int> near;
  for (size_t i = 0; i < faces.size(); ++i) {
    if (taken[i] || AngleDistance(faces[i].angle_rad, peak_angle) > 2 * kAngleBinRad ||
        std::abs(faces[i].offset_m - peak_offset) > 2 * offset_bin_m) {
      continue;
    }
    normal_sum += faces[i].area_m2 * faces[i].normal;
    near.push_back(static_cast<int>(i));
  }
  Plane plane;
  plane.normal = normal_sum.normalized();
  double offset_sum = 0, area_sum = 0;
  for (int i : near) {
    offset_sum += faces[i].area_m2 * plane.normal.dot(faces[i].centroid);
    area_sum += faces[i].area_m2;
  }
  plane.offset_m = offset_sum / area_sum;
  const double max_angle = std::max(4 * kAngleBinRad, o.max_normal_tilt_deg * kPi / 180);
  const double plane_angle = std::atan2(plane.normal.dot(e2), plane.normal.dot(e1));
  for (size_t i = 0; i < faces.size(); ++i) {
    if (taken[i] || AngleDistance(faces[i].angle_rad, plane_angle) > max_angle ||
        std::abs(plane.normal.dot(faces[i].centroid) - plane.offset_m) > o.plane_tolerance_m) {
      continue;
    }
    plane.faces.push_back(static_cast<int>(i));
  }
  if (plane.faces.empty()) return std::nullopt;
  return plane;
}

double Median(std::vector<int> values) {
  if (values.empty()) return 0;
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

// One connected region of a plane's raster: per column (from `first_column`) the cells
// filled, the top row and the bottom row.
struct Region {
  int first_column = 0;
  std::vector<int> count, top, bottom;
};

Region RegionColumns(const cv::Mat& labels, int label, const cv::Rect& box) {
  Region r;
  r.first_column = box.x;
  r.count.assign(box.width, 0);
  r.top.assign(box.width, box.y + box.height);
  r.bottom.assign(box.width, box.y - 1);
  for (int y = box.y; y < box.y + box.height; ++y) {
    const int* row = labels.ptr<int>(y);
    for (int x = box.x; x < box.x + box.width; ++x) {
      if (row[x] != label) continue;
      const int c = x - box.x;
      ++r.count[c];
      r.top[c] = std::min(r.top[c], y);
      r.bottom[c] = std::max(r.bottom[c], y);
    }
  }
  return r;
}

// The columns where the region is cut: where it changes between filled and a gap, and where
// its top edge steps (the local maximum of the step between the medians of three columns
// each side).
std::vector<std::pair<int, int>> RegionPieces(const Region& r, const FrontProposalOptions& o) {
  const int n = static_cast<int>(r.count.size());
  std::vector<int> nonzero;
  for (int c : r.count) {
    if (c > 0) nonzero.push_back(c);
  }
  const double typical_height = Median(nonzero);
  std::vector<bool> filled(n);
  for (int c = 0; c < n; ++c) filled[c] = r.count[c] >= o.gap_fill_share * typical_height;
  auto top_median = [&](int from, int to) {  // [from, to), filled columns only
    std::vector<int> tops;
    for (int c = std::max(0, from); c < std::min(n, to); ++c) {
      if (filled[c]) tops.push_back(r.top[c]);
    }
    return tops.empty() ? std::optional<double>() : std::optional<double>(Median(tops));
  };
  std::vector<double> step(n, 0);
  for (int c = 1; c < n; ++c) {
    const std::optional<double> left = top_median(c - 3, c), right = top_median(c, c + 3);
    if (left && right) step[c] = std::abs(*left - *right);
  }
  const double step_cells = o.top_step_m / o.cell_m;
  std::vector<std::pair<int, int>> pieces;
  int start = -1;
  for (int c = 0; c <= n; ++c) {
    const bool cut_here = c == n || !filled[c] ||
                          (start >= 0 && step[c] >= step_cells && step[c] >= step[c - 1] && (c + 1 >= n || step[c] > step[c + 1]));
    if (cut_here && start >= 0) {
      if (c - start >= 2) pieces.push_back({start, c});
      start = -1;
    }
    if (c < n && filled[c] && start < 0) start = c;
  }
  return pieces;
}

// Marks the cells whose centre lies inside the triangle (or on its edge). cv::fillConvexPoly
// also marks cells the edge only touches, one more on the right and bottom: the fronts came
// out a centimetre too wide and too tall.
void FillCellsWithCentreInside(const std::array<Eigen::Vector2d, 3>& t, cv::Mat* mask) {
  const double min_x = std::min({t[0].x(), t[1].x(), t[2].x()}), max_x = std::max({t[0].x(), t[1].x(), t[2].x()});
  const double min_y = std::min({t[0].y(), t[1].y(), t[2].y()}), max_y = std::max({t[0].y(), t[1].y(), t[2].y()});
  const int x0 = std::max(0, static_cast<int>(std::ceil(min_x))), x1 = std::min(mask->cols - 1, static_cast<int>(std::floor(max_x)));
  const int y0 = std::max(0, static_cast<int>(std::ceil(min_y))), y1 = std::min(mask->rows - 1, static_cast<int>(std::floor(max_y)));
  auto edge = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b, double x, double y) {
    return (b.x() - a.x()) * (y - a.y()) - (b.y() - a.y()) * (x - a.x());
  };
  const double area = edge(t[0], t[1], t[2].x(), t[2].y());
  if (area == 0) return;
  const double eps = 1e-9 * std::abs(area);
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      const double w0 = edge(t[1], t[2], x, y) * area, w1 = edge(t[2], t[0], x, y) * area, w2 = edge(t[0], t[1], x, y) * area;
      if (w0 >= -eps && w1 >= -eps && w2 >= -eps) mask->at<uint8_t>(y, x) = 255;
    }
  }
}

void AddPlaneProposals(const Plane& plane, int plane_index, const std::vector<VerticalFace>& faces,
                       const TriangleMesh& mesh, const Eigen::Vector3d& up, const FrontProposalOptions& o,
                       std::vector<FrontProposal>* out, FrontProposalStats* stats) {
  const Eigen::Vector3d right = up.cross(plane.normal).normalized();
  double u_min = 1e18, u_max = -1e18, v_min = 1e18, v_max = -1e18;
  for (int i : plane.faces) {
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d p = mesh.vertices[mesh.faces[faces[i].face][k]].cast<double>();
      u_min = std::min(u_min, p.dot(right));
      u_max = std::max(u_max, p.dot(right));
      v_min = std::min(v_min, p.dot(up));
      v_max = std::max(v_max, p.dot(up));
    }
  }
  const double cell = o.cell_m;
  const int cols = static_cast<int>(std::ceil((u_max - u_min) / cell)) + 2;
  const int rows = static_cast<int>(std::ceil((v_max - v_min) / cell)) + 2;
  if (static_cast<int64_t>(cols) * rows > 50'000'000) return;  // a plane of kilometres: no shelf
  cv::Mat mask = cv::Mat::zeros(rows, cols, CV_8UC1);
  for (int i : plane.faces) {
    std::array<Eigen::Vector2d, 3> corners;  // in cells; cell (x, y) spans x +- 0.5, y +- 0.5
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d p = mesh.vertices[mesh.faces[faces[i].face][k]].cast<double>();
      corners[k] = Eigen::Vector2d((p.dot(right) - u_min) / cell, (v_max - p.dot(up)) / cell);
    }
    FillCellsWithCentreInside(corners, &mask);
  }
  // Odd, so the opening is centred: OpenCV's dilate does not mirror an even kernel, and the
  // fronts came out shifted by a cell.
  const int strip = 2 * static_cast<int>(std::ceil(o.min_strip_m / cell / 2)) + 1;
  cv::morphologyEx(mask, mask, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(strip, strip)));
  cv::Mat labels, region_stats, centroids;
  const int count = cv::connectedComponentsWithStats(mask, labels, region_stats, centroids, 4, CV_32S);
  const int min_w = static_cast<int>(std::ceil(o.min_width_m / cell)), min_h = static_cast<int>(std::ceil(o.min_height_m / cell));
  for (int label = 1; label < count; ++label) {
    const cv::Rect box(region_stats.at<int>(label, cv::CC_STAT_LEFT), region_stats.at<int>(label, cv::CC_STAT_TOP),
                       region_stats.at<int>(label, cv::CC_STAT_WIDTH), region_stats.at<int>(label, cv::CC_STAT_HEIGHT));
    if (box.width < min_w || box.height < min_h) continue;
    if (stats) ++stats->regions;
    const Region region = RegionColumns(labels, label, box);
    const std::vector<std::pair<int, int>> pieces = RegionPieces(region, o);
    if (stats) stats->pieces += static_cast<int>(pieces.size());
    for (size_t i = 0; i < pieces.size(); ++i) {
      for (size_t j = i; j < pieces.size() && j < i + o.max_pieces_joined; ++j) {
        const int first = pieces[i].first, last = pieces[j].second;  // columns [first, last) of the region
        std::vector<int> tops, bottoms;
        for (int c = first; c < last; ++c) {
          if (region.count[c] == 0) continue;
          tops.push_back(region.top[c]);
          bottoms.push_back(region.bottom[c]);
        }
        FrontProposal p;
        p.plane = plane_index;
        p.origin_world = plane.normal * plane.offset_m;
        p.right_world = right;
        p.up_world = up;
        // Cell (x, y) spans x +- 0.5, y +- 0.5 of the raster.
        p.left_m = u_min + (region.first_column + first - 0.5) * cell;
        p.right_m = u_min + (region.first_column + last - 0.5) * cell;
        p.top_m = v_max - (Median(tops) - 0.5) * cell;
        p.bottom_m = v_max - (Median(bottoms) + 0.5) * cell;
        const double width = p.right_m - p.left_m, height = p.top_m - p.bottom_m;
        if (width < o.min_width_m || width > o.max_width_m || height < o.min_height_m || height > o.max_height_m) continue;
        out->push_back(p);
      }
    }
  }
}

}  // namespace

absl::Status FrontProposalOptions::Validate() const {
  auto positive = [](double v, const char* name) -> absl::Status {
    if (!(v > 0)) return absl::InvalidArgumentError(absl::StrCat("front proposals: ", name, " must be > 0, got ", v));
    return absl::OkStatus();
  };
  for (const auto& [v, name] :
       std::vector<std::pair<double, const char*>>{{cell_m, "cell_m"}, {plane_tolerance_m, "plane_tolerance_m"},
                                                   {min_plane_area_m2, "min_plane_area_m2"}, {min_strip_m, "min_strip_m"},
                                                   {top_step_m, "top_step_m"}, {min_width_m, "min_width_m"},
                                                   {min_height_m, "min_height_m"}}) {
    if (absl::Status s = positive(v, name); !s.ok()) return s;
  }
  if (!(max_normal_tilt_deg > 0 && max_normal_tilt_deg < 45))
    return absl::InvalidArgumentError(absl::StrCat("front proposals: max_normal_tilt_deg must be in (0, 45), got ", max_normal_tilt_deg));
  if (!(gap_fill_share > 0 && gap_fill_share <= 1))
    return absl::InvalidArgumentError(absl::StrCat("front proposals: gap_fill_share must be in (0, 1], got ", gap_fill_share));
  if (!(max_width_m >= min_width_m) || !(max_height_m >= min_height_m))
    return absl::InvalidArgumentError("front proposals: the maximum width and height must not be below the minimum");
  if (max_planes < 1 || max_pieces_joined < 1)
    return absl::InvalidArgumentError("front proposals: max_planes and max_pieces_joined must be >= 1");
  return absl::OkStatus();
}

std::array<Eigen::Vector3d, 4> FrontProposal::Corners() const {
  auto at = [&](double u, double v) -> Eigen::Vector3d { return origin_world + u * right_world + v * up_world; };
  return {at(left_m, top_m), at(right_m, top_m), at(right_m, bottom_m), at(left_m, bottom_m)};
}

absl::StatusOr<std::vector<FrontProposal>> ProposeFronts(const TriangleMesh& mesh, const Eigen::Vector3d& up_world,
                                                         const FrontProposalOptions& options,
                                                         FrontProposalStats* stats) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (!(up_world.norm() > 0) || !up_world.allFinite())
    return absl::InvalidArgumentError("front proposals: the up direction is zero or not finite");
  if (absl::Status s = ValidateFaceIndices(mesh.faces, mesh.vertices.size()); !s.ok()) return s;
  const Eigen::Vector3d up = up_world.normalized();
  const Eigen::Vector3d e1 = up.unitOrthogonal(), e2 = up.cross(e1);
  const std::vector<VerticalFace> faces = VerticalFaces(mesh, up, e1, e2, options.max_normal_tilt_deg * kPi / 180);
  std::vector<bool> taken(faces.size(), false);
  std::vector<FrontProposal> out;
  FrontProposalStats local;
  for (int p = 0; p < options.max_planes; ++p) {
    std::optional<Plane> plane = NextPlane(faces, taken, e1, e2, options);
    if (!plane) break;
    for (int i : plane->faces) taken[i] = true;
    ++local.planes;
    AddPlaneProposals(*plane, p, faces, mesh, up, options, &out, &local);
  }
  std::stable_sort(out.begin(), out.end(), [](const FrontProposal& a, const FrontProposal& b) {
    return a.plane != b.plane ? a.plane < b.plane : a.left_m < b.left_m;
  });
  if (stats) *stats = local;
  return out;
}

Eigen::Vector3d MeanCameraUp(const std::vector<Rigid3d>& world_from_cameras) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const Rigid3d& pose : world_from_cameras) sum += pose.rotation * Eigen::Vector3d(0, -1, 0);
  return sum.norm() > 0 ? Eigen::Vector3d(sum.normalized()) : Eigen::Vector3d::Zero();
}

namespace {

double PolygonAreaPx(const std::vector<Eigen::Vector2d>& polygon) {
  std::vector<cv::Point2f> points;
  for (const Eigen::Vector2d& p : polygon) points.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
  return cv::contourArea(points);
}

// view_px = H * reference_px, in the view's image (a crop of the frame at crop_origin_px).
std::optional<Eigen::Matrix3d> ViewFromReference(const FrontView& view, const std::array<Eigen::Vector3d, 4>& corners,
                                                 int width, int height) {
  const std::optional<Eigen::Matrix3d> h =
      FrameFromReference(*view.camera, view.world_from_camera, corners, width, height);
  if (!h) return std::nullopt;
  Eigen::Matrix3d shift = Eigen::Matrix3d::Identity();
  shift.topRightCorner<2, 1>() = -view.crop_origin_px;
  return shift * *h;
}

// The mean over the views of the reference's correlation with the frame where `front` puts
// it: plain, or of the texture alone (high_pass).
std::optional<double> MeanCorrelation(const FrontProposal& front, const std::vector<FrontView>& views,
                                      const features::GrayImage& reference, const FrontMatchOptions& o,
                                      bool high_pass, int* compared) {
  const std::array<Eigen::Vector3d, 4> corners = front.Corners();
  double sum = 0;
  int n = 0;
  for (const FrontView& view : views) {
    const std::optional<Eigen::Matrix3d> h = ViewFromReference(view, corners, reference.width, reference.height);
    if (!h) continue;
    const double sigma = high_pass ? o.high_pass_fraction * std::sqrt(PolygonAreaPx(view.outline_px)) : 0;
    const std::optional<double> ncc = ReferenceCorrelation(*view.frame, reference, *h, view.outline_px, 400, sigma);
    if (!ncc) continue;
    sum += *ncc;
    ++n;
  }
  if (compared) *compared = std::max(*compared, n);
  return n > 0 ? std::optional<double>(sum / n) : std::nullopt;
}

// Steepest ascent of the mean correlation over the four edges: of the eight moves of one edge
// by a step, the best, while it raises the correlation; then again with half the step.
// (Moving one edge after the other stalls: with the top a centimetre off, the left edge's
// best place is off too.)
double RefineEdges(const std::vector<FrontView>& views, const features::GrayImage& reference,
                   const FrontMatchOptions& o, double ncc, FrontProposal* front) {
  const FrontProposal proposed = *front;
  for (const double step : {o.refine_step_m, o.refine_step_m / 2}) {
    for (int iteration = 0; iteration < o.refine_max_steps; ++iteration) {
      FrontProposal best = *front;
      double best_ncc = ncc;
      for (double FrontProposal::*edge : {&FrontProposal::left_m, &FrontProposal::right_m, &FrontProposal::bottom_m,
                                          &FrontProposal::top_m}) {
        for (const double direction : {1.0, -1.0}) {
          FrontProposal trial = *front;
          trial.*edge += direction * step;
          // The mesh's edges are a voxel or two off, no more: a front shrunk to a patch of
          // itself correlates with any smooth reference.
          if (std::abs(trial.*edge - proposed.*edge) > o.refine_max_shift_m + 1e-9) continue;
          const std::optional<double> value = MeanCorrelation(trial, views, reference, o, /*high_pass=*/false, nullptr);
          if (value && *value > best_ncc) {
            best_ncc = *value;
            best = trial;
          }
        }
      }
      if (best_ncc <= ncc) break;
      ncc = best_ncc;
      *front = best;
    }
  }
  return ncc;
}

cv::Mat CvRgb(const features::RgbImage& image) {
  return cv::Mat(image.height, image.width, CV_8UC3, const_cast<uint8_t*>(image.rgb.data()));
}

// The colour errors of two references where the front puts them (b resized to a's size: both
// are stretched onto the same front), summed over the views on the pixels where they
// differ, each after its own gain and offset for the light; nullopt when fewer than
// min_differing_pixels such pixels are in view.
std::optional<std::pair<double, double>> ContestErrors(const FrontProposal& front, const std::vector<FrontView>& views,
                                                       const features::RgbImage& a, const features::RgbImage& b,
                                                       const FrontMatchOptions& o) {
  constexpr int kDifferingLevels = 60;  // summed over RGB
  const cv::Mat ref_a = CvRgb(a);
  cv::Mat ref_b = CvRgb(b);
  if (ref_b.size() != ref_a.size()) cv::resize(CvRgb(b), ref_b, ref_a.size(), 0, 0, cv::INTER_AREA);
  double error_a = 0, error_b = 0;
  int64_t differing = 0;
  for (const FrontView& view : views) {
    if (!view.frame_rgb) continue;
    const std::optional<Eigen::Matrix3d> h = ViewFromReference(view, front.Corners(), a.width, a.height);
    if (!h) continue;
    cv::Mat frame_from_reference(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) frame_from_reference.at<double>(r, c) = (*h)(r, c);
    }
    cv::Mat warped;
    cv::warpPerspective(CvRgb(*view.frame_rgb), warped, frame_from_reference, ref_a.size(),
                        cv::INTER_AREA | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT);
    // The visible outline, in the reference.
    const Eigen::Matrix3d reference_from_frame = h->inverse();
    std::vector<cv::Point> outline;
    for (const Eigen::Vector2d& p : view.outline_px) {
      const Eigen::Vector3d q = reference_from_frame * p.homogeneous();
      if (!(q.z() > 0)) continue;
      outline.emplace_back(static_cast<int>(std::lround(q.x() / q.z())), static_cast<int>(std::lround(q.y() / q.z())));
    }
    if (outline.size() < 3) continue;
    cv::Mat mask = cv::Mat::zeros(ref_a.size(), CV_8UC1);
    cv::fillConvexPoly(mask, outline, cv::Scalar(255));
    const LightFit light_a = FitLight(ref_a, warped, mask), light_b = FitLight(ref_b, warped, mask);
    for (int y = 0; y < ref_a.rows; ++y) {
      const uint8_t* m = mask.ptr<uint8_t>(y);
      const cv::Vec3b* pa = ref_a.ptr<cv::Vec3b>(y);
      const cv::Vec3b* pb = ref_b.ptr<cv::Vec3b>(y);
      const cv::Vec3b* pw = warped.ptr<cv::Vec3b>(y);
      for (int x = 0; x < ref_a.cols; ++x) {
        if (!m[x]) continue;
        int difference = 0;
        for (int c = 0; c < 3; ++c) difference += std::abs(pa[x][c] - pb[x][c]);
        if (difference < kDifferingLevels) continue;
        ++differing;
        for (int c = 0; c < 3; ++c) {
          error_a += std::abs(light_a.gain * pa[x][c] + light_a.offset - pw[x][c]);
          error_b += std::abs(light_b.gain * pb[x][c] + light_b.offset - pw[x][c]);
        }
      }
    }
  }
  if (differing < o.min_differing_pixels) return std::nullopt;
  return std::make_pair(error_a, error_b);
}

// The winner of a contest between `best` and the other ROIs' references whose correlation
// is within the margin of it (look-alikes, or designs alike on the whole), on the best one's
// front; -1 when one does not beat another clearly, or what differs is not in view.
int LookAlikeContest(size_t best, const std::vector<double>& ncc, const std::vector<FrontView>& views,
                     const FrontReferences& references, const FrontProposal& front, const FrontMatchOptions& o,
                     std::vector<bool>* contested) {
  size_t champion = best;
  for (size_t r = 0; r < references.grey.size(); ++r) {
    if (r == best || references.roi_id[r] == references.roi_id[best] || ncc[r] < ncc[best] - o.margin) {
      continue;
    }
    (*contested)[r] = (*contested)[best] = true;
    if (!references.rgb[champion] || !references.rgb[r]) return -1;
    const std::optional<std::pair<double, double>> errors =
        ContestErrors(front, views, *references.rgb[champion], *references.rgb[r], o);
    if (!errors) return -1;
    const auto [own, other] = *errors;
    if (other < (1 - o.lookalike_min_relative_margin) * own) {
      champion = r;
    } else if (!(own < (1 - o.lookalike_min_relative_margin) * other)) {
      return -1;
    }
  }
  return static_cast<int>(champion);
}

}  // namespace

FrontMatch MatchFront(const FrontProposal& proposal, const std::vector<FrontView>& views,
                      const FrontReferences& refs, const FrontMatchOptions& options) {
  const std::vector<features::GrayImage>& references = refs.grey;
  const std::vector<int>& roi_of_reference = refs.roi_id;
  FrontMatch out;
  out.front = proposal;
  // Ranked and refined by the plain correlation, which a centimetre off still finds; decided
  // by the texture's, which a brightness gradient shared by chance does not fool.
  std::vector<double> plain(references.size(), -2), ncc(references.size(), -2);
  std::vector<FrontProposal> fronts(references.size(), proposal);
  for (size_t r = 0; r < references.size(); ++r) {
    const std::optional<double> value = MeanCorrelation(proposal, views, references[r], options, false, &out.views);
    if (!value) continue;
    plain[r] = *value;
    ++out.references_compared;
  }
  std::vector<size_t> order(references.size());
  for (size_t r = 0; r < order.size(); ++r) order[r] = r;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return plain[a] > plain[b]; });
  for (int k = 0; k < options.refine_references && k < static_cast<int>(order.size()); ++k) {
    const size_t r = order[k];
    if (plain[r] < options.refine_from_ncc) break;
    RefineEdges(views, references[r], options, plain[r], &fronts[r]);
  }
  for (size_t r = 0; r < references.size(); ++r) {
    if (plain[r] < -1) continue;
    const std::optional<double> value = MeanCorrelation(fronts[r], views, references[r], options, true, nullptr);
    if (value) ncc[r] = *value;
  }
  size_t best = static_cast<size_t>(std::max_element(ncc.begin(), ncc.end()) - ncc.begin());
  if (references.empty() || ncc[best] < -1) return out;
  out.best = static_cast<int>(best);
  out.ncc = ncc[best];
  // References that (nearly) tie on the whole front are told apart where they differ.
  std::vector<bool> contested(references.size(), false);
  const int champion = LookAlikeContest(best, ncc, views, refs, fronts[best], options, &contested);
  if (champion < 0) return out;
  if (static_cast<size_t>(champion) != best) fronts[champion] = fronts[best];
  best = static_cast<size_t>(champion);
  out.best = champion;
  out.ncc = ncc[best];
  for (size_t r = 0; r < references.size(); ++r) {
    if (roi_of_reference[r] == roi_of_reference[best] || contested[r] || ncc[r] <= out.runner_up_ncc) continue;
    out.runner_up = static_cast<int>(r);
    out.runner_up_ncc = ncc[r];
  }
  if (ncc[best] < options.min_ncc || ncc[best] - out.runner_up_ncc < options.margin) return out;
  out.reference = static_cast<int>(best);
  out.front = fronts[best];
  return out;
}

}  // namespace a3d::roi

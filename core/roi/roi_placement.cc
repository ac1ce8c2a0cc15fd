#include "core/roi/roi_placement.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <random>
#include <set>
#include <tuple>
#include <utility>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_format.h"
#include "core/raycast/raycast_scene.h"
#include "core/util/status.h"

namespace a3d::roi {
namespace {

constexpr double kDegToRad = M_PI / 180.0;
// RANSAC for a detection's plane: few iterations suffice with >= 60 % inliers
// (1 - 0.6^3)^40 < 1e-4; a fixed seed keeps the result reproducible.
constexpr int kPlaneRansacIterations = 40;
constexpr uint32_t kPlaneRansacSeed = 1;
// Two placements of different ROIs are at one place when their centres are within this
// fraction of the smaller diagonal and their planes within kSamePlaceMaxAngleDeg.
constexpr double kSamePlaceCentreFraction = 0.5;
constexpr double kSamePlaceMaxAngleDeg = 30;

struct Plane {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // unit
  double offset = 0;                                  // normal . p = offset on the plane
  double Distance(const Eigen::Vector3d& p) const { return normal.dot(p) - offset; }
};

// The ray origin + t * direction meets the plane at t (nullopt when parallel or behind).
std::optional<double> RayPlane(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction, const Plane& plane) {
  const double denominator = plane.normal.dot(direction);
  if (std::abs(denominator) < 1e-12) return std::nullopt;
  const double t = (plane.offset - plane.normal.dot(origin)) / denominator;
  if (!(t > 0)) return std::nullopt;
  return t;
}

std::optional<Plane> PlaneThrough(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d n = (b - a).cross(c - a);
  if (n.norm() < 1e-12) return std::nullopt;
  Plane plane;
  plane.normal = n.normalized();
  plane.offset = plane.normal.dot(a);
  return plane;
}

// Least squares plane through the points (the smallest singular vector of the centred set).
Plane FitPlane(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& p : points) scatter += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(scatter);
  Plane plane;
  plane.normal = solver.eigenvectors().col(0).normalized();
  plane.offset = plane.normal.dot(mean);
  return plane;
}

std::vector<Eigen::Vector3d> Inliers(const std::vector<Eigen::Vector3d>& points, const Plane& plane, double tolerance) {
  std::vector<Eigen::Vector3d> inliers;
  for (const Eigen::Vector3d& p : points) {
    if (std::abs(plane.Distance(p)) <= tolerance) inliers.push_back(p);
  }
  return inliers;
}

// RANSAC over point triples, then least squares on the best triple's inliers (twice).
std::optional<Plane> RobustPlane(const std::vector<Eigen::Vector3d>& points, double tolerance, double min_share) {
  std::mt19937 random(kPlaneRansacSeed);
  std::uniform_int_distribution<size_t> pick(0, points.size() - 1);
  size_t best_count = 0;
  Plane best;
  for (int i = 0; i < kPlaneRansacIterations; ++i) {
    const std::optional<Plane> candidate = PlaneThrough(points[pick(random)], points[pick(random)], points[pick(random)]);
    if (!candidate) continue;
    const size_t count = Inliers(points, *candidate, tolerance).size();
    if (count > best_count) {
      best_count = count;
      best = *candidate;
    }
  }
  if (best_count < 3) return std::nullopt;
  for (int refine = 0; refine < 2; ++refine) {
    const std::vector<Eigen::Vector3d> inliers = Inliers(points, best, tolerance);
    if (inliers.size() < 3) return std::nullopt;
    best = FitPlane(inliers);
  }
  const size_t inlier_count = Inliers(points, best, tolerance).size();
  if (static_cast<double>(inlier_count) < min_share * static_cast<double>(points.size())) return std::nullopt;
  return best;
}

Eigen::Vector2d ApplyHomography(const Eigen::Matrix3d& h, double u, double v) {
  const Eigen::Vector3d p = h * Eigen::Vector3d(u, v, 1);
  return p.head<2>() / p.z();
}

// The point at (u, v) of the quad's bilinear patch (planar, so on the quad's plane).
Eigen::Vector3d Bilinear(const std::array<Eigen::Vector3d, 4>& c, double u, double v) {
  return (1 - u) * (1 - v) * c[0] + u * (1 - v) * c[1] + u * v * c[2] + (1 - u) * v * c[3];
}

Eigen::Vector3d Centre(const std::array<Eigen::Vector3d, 4>& c) { return 0.25 * (c[0] + c[1] + c[2] + c[3]); }

double Diagonal(const std::array<Eigen::Vector3d, 4>& c) {
  return 0.5 * ((c[2] - c[0]).norm() + (c[3] - c[1]).norm());
}

Eigen::Vector3d QuadNormal(const std::array<Eigen::Vector3d, 4>& c) {
  const Eigen::Vector3d n = (c[2] - c[0]).cross(c[3] - c[1]);
  return n.norm() > 0 ? n.normalized() : Eigen::Vector3d::UnitZ();
}

double MeanCornerDistance(const std::array<Eigen::Vector3d, 4>& a, const std::array<Eigen::Vector3d, 4>& b) {
  double sum = 0;
  for (int i = 0; i < 4; ++i) sum += (a[i] - b[i]).norm();
  return sum / 4;
}

double Median(std::vector<double> values) {
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  double median = values[mid];
  if (values.size() % 2 == 0) median = 0.5 * (median + *std::max_element(values.begin(), values.begin() + mid));
  return median;
}

struct LiftedQuad {
  int64_t detection = 0;  // AddDetection's count
  int roi_id = 0;
  int part = 0;
  int64_t frame_index = 0;
  double score = 0;
  std::array<Eigen::Vector3d, 4> corners_world;
};

struct Cluster {
  int roi_id = 0;
  int part = 0;
  std::array<Eigen::Vector3d, 4> mean_corners;
  std::vector<const LiftedQuad*> members;
};

std::vector<int64_t> DetectionsOf(const Cluster& cluster) {
  std::vector<int64_t> ids;
  for (const LiftedQuad* quad : cluster.members) ids.push_back(quad->detection);
  return ids;
}

RoiPlacement PlacementOf(const Cluster& cluster) {
  RoiPlacement placement;
  placement.roi_id = cluster.roi_id;
  placement.part = cluster.part;
  std::set<int64_t> frames;
  double score_sum = 0;
  for (const LiftedQuad* quad : cluster.members) {
    frames.insert(quad->frame_index);
    score_sum += quad->score;
  }
  for (int corner = 0; corner < 4; ++corner) {
    for (int axis = 0; axis < 3; ++axis) {
      std::vector<double> values;
      for (const LiftedQuad* quad : cluster.members) values.push_back(quad->corners_world[corner][axis]);
      placement.corners_world[corner][axis] = Median(std::move(values));
    }
  }
  placement.frames = static_cast<int>(frames.size());
  placement.frame_indices.assign(frames.begin(), frames.end());
  placement.detections = static_cast<int>(cluster.members.size());
  placement.score = score_sum / static_cast<double>(cluster.members.size());
  return placement;
}

bool SamePlace(const RoiPlacement& a, const RoiPlacement& b) {
  const double reach = kSamePlaceCentreFraction * std::min(Diagonal(a.corners_world), Diagonal(b.corners_world));
  if ((Centre(a.corners_world) - Centre(b.corners_world)).norm() > reach) return false;
  return std::abs(QuadNormal(a.corners_world).dot(QuadNormal(b.corners_world))) >= std::cos(kSamePlaceMaxAngleDeg * kDegToRad);
}

absl::Status CheckRange(const char* name, double value, double low, double high) {
  if (std::isfinite(value) && value >= low && value <= high) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrFormat("RoiPlacementOptions.%s must be in [%g, %g], got %g", name, low, high, value));
}

std::vector<cv::Point2f> ToCv(const std::vector<Eigen::Vector2d>& points) {
  std::vector<cv::Point2f> out;
  for (const Eigen::Vector2d& p : points) out.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
  return out;
}

// The image rectangle in pixel coordinates, counter-clockwise as OpenCV's y-down frame sees it.
std::vector<cv::Point2f> ImageRectangle(const Camera& camera) {
  const float right = static_cast<float>(camera.width) - 0.5f, bottom = static_cast<float>(camera.height) - 0.5f;
  return {{-0.5f, -0.5f}, {right, -0.5f}, {right, bottom}, {-0.5f, bottom}};
}

bool InImageRectangle(const Camera& camera, const Eigen::Vector2d& p) {
  constexpr double kSlackPx = 1e-3;  // the cut's own vertices lie on the border
  return p.x() >= -0.5 - kSlackPx && p.y() >= -0.5 - kSlackPx && p.x() <= camera.width - 0.5 + kSlackPx &&
         p.y() <= camera.height - 0.5 + kSlackPx;
}

}  // namespace

absl::Status RoiPlacementOptions::Validate() const {
  A3D_RETURN_IF_ERROR(CheckRange("lift_grid", lift_grid, 3, 64));
  A3D_RETURN_IF_ERROR(CheckRange("plane_inlier_m", plane_inlier_m, 1e-5, 1));
  A3D_RETURN_IF_ERROR(CheckRange("min_plane_hits", min_plane_hits, 3, 4096));
  A3D_RETURN_IF_ERROR(CheckRange("min_plane_inlier_share", min_plane_inlier_share, 0, 1));
  A3D_RETURN_IF_ERROR(CheckRange("max_corner_angle_deg", max_corner_angle_deg, 0, 89.9));
  A3D_RETURN_IF_ERROR(CheckRange("merge_fraction", merge_fraction, 0.001, 2));
  A3D_RETURN_IF_ERROR(CheckRange("min_frames", min_frames, 1, 1e6));
  A3D_RETURN_IF_ERROR(CheckRange("conflict_support_ratio", conflict_support_ratio, 1, 1e6));
  A3D_RETURN_IF_ERROR(CheckRange("outline_grid", outline_grid, 2, 256));
  A3D_RETURN_IF_ERROR(CheckRange("occlusion_tolerance_m", occlusion_tolerance_m, 0, 10));
  A3D_RETURN_IF_ERROR(CheckRange("min_outline_area_px", min_outline_area_px, 0, 1e9));
  A3D_RETURN_IF_ERROR(CheckRange("min_visible_share", min_visible_share, 0, 1));
  A3D_RETURN_IF_ERROR(CheckRange("min_depth_m", min_depth_m, 0, 100));
  if (lift_grid * lift_grid < min_plane_hits) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "RoiPlacementOptions.min_plane_hits (%d) is more than the lift_grid's %d x %d rays", min_plane_hits, lift_grid, lift_grid));
  }
  return absl::OkStatus();
}

std::optional<Eigen::Matrix3d> SquareToQuad(const std::array<Eigen::Vector2d, 4>& corners) {
  // Heckbert's closed form for the square-to-quadrilateral mapping.
  const Eigen::Vector2d& p0 = corners[0];
  const Eigen::Vector2d& p1 = corners[1];
  const Eigen::Vector2d& p2 = corners[2];
  const Eigen::Vector2d& p3 = corners[3];
  const Eigen::Vector2d sum = p0 - p1 + p2 - p3;
  const Eigen::Vector2d d1 = p1 - p2, d2 = p3 - p2;
  const double det = d1.x() * d2.y() - d2.x() * d1.y();
  if (std::abs(det) < 1e-12) return std::nullopt;
  const double g = (sum.x() * d2.y() - d2.x() * sum.y()) / det;
  const double h = (d1.x() * sum.y() - sum.x() * d1.y()) / det;
  Eigen::Matrix3d m;
  m << p1.x() - p0.x() + g * p1.x(), p3.x() - p0.x() + h * p3.x(), p0.x(),  //
      p1.y() - p0.y() + g * p1.y(), p3.y() - p0.y() + h * p3.y(), p0.y(),   //
      g, h, 1;
  if (!m.allFinite() || std::abs(m.determinant()) < 1e-12) return std::nullopt;
  return m;
}

struct RoiPlacementFinder::Impl {
  RoiPlacementOptions options;
  std::unique_ptr<RaycastScene> scene;
  std::vector<LiftedQuad> lifted;
  PlacementStats stats;
  std::vector<int64_t> contradicted;  // detections of placements that lost a look-alike conflict
  std::vector<RoiPlacement> few_frames;  // clusters dropped for too few frames

  std::optional<std::array<Eigen::Vector3d, 4>> Lift(const Camera& camera, const Rigid3d& world_from_camera,
                                                     const DetectedQuad& detection);
  std::vector<Cluster> ClusterLifted() const;
  // `detections[i]`: the detections of placements[i]; both are filtered together.
  void DropConflicts(std::vector<RoiPlacement>* placements, std::vector<std::vector<int64_t>>* detections);
  std::optional<PlacementOutline> Outline(const Camera& camera, const Rigid3d& world_from_camera,
                                          const Rigid3d& camera_from_world, const RoiPlacement& placement) const;
};

std::optional<std::array<Eigen::Vector3d, 4>> RoiPlacementFinder::Impl::Lift(const Camera& camera,
                                                                             const Rigid3d& world_from_camera,
                                                                             const DetectedQuad& detection) {
  const std::optional<Eigen::Matrix3d> frame_from_square = SquareToQuad(detection.corners_px);
  if (!frame_from_square) {
    ++stats.corner_failed;
    return std::nullopt;
  }
  const Eigen::Vector3d origin = world_from_camera.translation;
  const Eigen::Matrix3d world_rotation = world_from_camera.rotation.toRotationMatrix();
  std::vector<Eigen::Vector3d> hits;
  const int n = options.lift_grid;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const Eigen::Vector2d pixel = ApplyHomography(*frame_from_square, (i + 0.5) / n, (j + 0.5) / n);
      if (!camera.IsInImage(pixel)) continue;
      const std::optional<Eigen::Vector3d> ray = camera.PixelToRay(pixel);
      if (!ray) continue;
      const Eigen::Vector3d direction = world_rotation * *ray;
      const RayHit hit = scene->Cast(origin.cast<float>(), direction.cast<float>());
      if (hit.hit()) hits.push_back(origin + static_cast<double>(hit.distance_m) * direction);
    }
  }
  if (static_cast<int>(hits.size()) < options.min_plane_hits) {
    ++stats.too_few_hits;
    return std::nullopt;
  }
  const std::optional<Plane> plane = RobustPlane(hits, options.plane_inlier_m, options.min_plane_inlier_share);
  if (!plane) {
    ++stats.not_planar;
    return std::nullopt;
  }
  const double min_cos = std::cos(options.max_corner_angle_deg * kDegToRad);
  std::array<Eigen::Vector3d, 4> corners;
  for (int k = 0; k < 4; ++k) {
    const std::optional<Eigen::Vector3d> ray = camera.PixelToRay(detection.corners_px[k]);
    const Eigen::Vector3d direction = ray ? Eigen::Vector3d(world_rotation * *ray) : Eigen::Vector3d::Zero();
    const std::optional<double> t = ray ? RayPlane(origin, direction, *plane) : std::nullopt;
    if (!t || std::abs(plane->normal.dot(direction)) < min_cos) {
      ++stats.corner_failed;
      return std::nullopt;
    }
    corners[k] = origin + *t * direction;
  }
  return corners;
}

// Greedy, strongest detections first: a quad joins the first cluster of its ROI part whose
// running mean it agrees with, else starts one.
std::vector<Cluster> RoiPlacementFinder::Impl::ClusterLifted() const {
  std::vector<const LiftedQuad*> order;
  for (const LiftedQuad& quad : lifted) order.push_back(&quad);
  std::stable_sort(order.begin(), order.end(), [](const LiftedQuad* a, const LiftedQuad* b) { return a->score > b->score; });
  std::vector<Cluster> clusters;
  for (const LiftedQuad* quad : order) {
    Cluster* home = nullptr;
    for (Cluster& cluster : clusters) {
      if (cluster.roi_id != quad->roi_id || cluster.part != quad->part) continue;
      const double reach = options.merge_fraction * Diagonal(cluster.mean_corners);
      if (MeanCornerDistance(cluster.mean_corners, quad->corners_world) <= reach) {
        home = &cluster;
        break;
      }
    }
    if (!home) {
      clusters.push_back({quad->roi_id, quad->part, quad->corners_world, {}});
      home = &clusters.back();
    }
    home->members.push_back(quad);
    const double weight = 1.0 / static_cast<double>(home->members.size());
    for (int k = 0; k < 4; ++k) home->mean_corners[k] += weight * (quad->corners_world[k] - home->mean_corners[k]);
  }
  return clusters;
}

// Placements at one place: of one ROI part, the better supported stays (a duplicate the
// greedy clustering split); of different ROIs, the one with conflict_support_ratio times
// the other's frames, else neither (undecidable look-alikes).
void RoiPlacementFinder::Impl::DropConflicts(std::vector<RoiPlacement>* placements,
                                             std::vector<std::vector<int64_t>>* detections) {
  std::vector<bool> duplicate(placements->size(), false), lost(placements->size(), false);
  for (size_t a = 0; a < placements->size(); ++a) {
    for (size_t b = a + 1; b < placements->size(); ++b) {
      const RoiPlacement& pa = (*placements)[a];
      const RoiPlacement& pb = (*placements)[b];
      if (!SamePlace(pa, pb)) continue;
      if (pa.roi_id == pb.roi_id && pa.part == pb.part) {
        duplicate[pa.frames >= pb.frames ? b : a] = true;
        continue;
      }
      if (pa.roi_id == pb.roi_id) continue;  // two parts of one ROI may touch
      const bool a_wins = pa.frames >= options.conflict_support_ratio * pb.frames;
      const bool b_wins = pb.frames >= options.conflict_support_ratio * pa.frames;
      if (!b_wins) lost[b] = true;
      if (!a_wins) lost[a] = true;
    }
  }
  std::vector<RoiPlacement> kept;
  std::vector<std::vector<int64_t>> kept_detections;
  for (size_t i = 0; i < placements->size(); ++i) {
    if (lost[i]) contradicted.insert(contradicted.end(), (*detections)[i].begin(), (*detections)[i].end());
    if (duplicate[i] || lost[i]) {
      ++stats.dropped_conflict;
    } else {
      kept.push_back((*placements)[i]);
      kept_detections.push_back(std::move((*detections)[i]));
    }
  }
  std::sort(contradicted.begin(), contradicted.end());
  *placements = std::move(kept);
  *detections = std::move(kept_detections);
}

std::optional<PlacementOutline> RoiPlacementFinder::Impl::Outline(const Camera& camera, const Rigid3d& world_from_camera,
                                                                  const Rigid3d& camera_from_world,
                                                                  const RoiPlacement& placement) const {
  // The quad in the image: every corner in front, then cut by the image border.
  std::vector<Eigen::Vector2d> quad_px;
  for (const Eigen::Vector3d& corner : placement.corners_world) {
    const Eigen::Vector3d p_camera = camera_from_world * corner;
    if (p_camera.z() < options.min_depth_m) return std::nullopt;
    const std::optional<Eigen::Vector2d> pixel = camera.Project(p_camera);
    if (!pixel) return std::nullopt;
    quad_px.push_back(*pixel);
  }
  std::vector<cv::Point2f> quad = ToCv(quad_px);
  if (cv::contourArea(quad, true) < 0) std::reverse(quad.begin(), quad.end());
  std::vector<cv::Point2f> cut;
  const float cut_area = cv::intersectConvexConvex(quad, ImageRectangle(camera), cut, true);
  if (!(cut_area >= options.min_outline_area_px) || cut.size() < 3) return std::nullopt;

  // Samples: the quad's grid, and the points of its plane under the cut's vertices.
  std::vector<Eigen::Vector3d> samples;
  const int n = options.outline_grid;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) samples.push_back(Bilinear(placement.corners_world, i / (n - 1.0), j / (n - 1.0)));
  }
  const Eigen::Vector3d normal = QuadNormal(placement.corners_world);
  const Plane plane{normal, normal.dot(Centre(placement.corners_world))};
  const Eigen::Vector3d origin = world_from_camera.translation;
  const Eigen::Matrix3d world_rotation = world_from_camera.rotation.toRotationMatrix();
  for (const cv::Point2f& vertex : cut) {
    const std::optional<Eigen::Vector3d> ray = camera.PixelToRay(Eigen::Vector2d(vertex.x, vertex.y));
    if (!ray) continue;
    const Eigen::Vector3d direction = world_rotation * *ray;
    if (const std::optional<double> t = RayPlane(origin, direction, plane)) samples.push_back(origin + *t * direction);
  }

  std::vector<Eigen::Vector2d> visible_px;
  int in_image = 0;
  for (const Eigen::Vector3d& sample : samples) {
    const Eigen::Vector3d p_camera = camera_from_world * sample;
    if (p_camera.z() < options.min_depth_m) continue;
    const std::optional<Eigen::Vector2d> pixel = camera.Project(p_camera);
    if (!pixel || !InImageRectangle(camera, *pixel)) continue;
    ++in_image;
    const Eigen::Vector3d toward = sample - origin;
    const double distance = toward.norm();
    const RayHit hit = scene->Cast(origin.cast<float>(), toward.cast<float>());
    // No hit: the mesh has a hole where the plane is; the plane says the package is there.
    if (hit.hit() && hit.distance_m < distance - options.occlusion_tolerance_m) continue;
    visible_px.push_back(pixel->cwiseMax(Eigen::Vector2d::Constant(-0.5))
                             .cwiseMin(Eigen::Vector2d(camera.width - 0.5, camera.height - 0.5)));
  }
  if (visible_px.size() < 3) return std::nullopt;
  const double visible_share = static_cast<double>(visible_px.size()) / in_image;
  if (visible_share < options.min_visible_share) return std::nullopt;
  std::vector<cv::Point2f> hull;
  cv::convexHull(ToCv(visible_px), hull, /*clockwise=*/false);
  if (hull.size() < 3 || std::abs(cv::contourArea(hull)) < options.min_outline_area_px) return std::nullopt;
  PlacementOutline outline;
  outline.roi_id = placement.roi_id;
  outline.part = placement.part;
  for (const cv::Point2f& p : hull) outline.polygon_px.emplace_back(p.x, p.y);
  outline.visible_share = visible_share;
  return outline;
}

absl::StatusOr<std::unique_ptr<RoiPlacementFinder>> RoiPlacementFinder::Create(const TriangleMesh& mesh,
                                                                               const RoiPlacementOptions& options) {
  A3D_RETURN_IF_ERROR(options.Validate());
  A3D_RETURN_IF_ERROR(ValidateMesh(mesh));
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  A3D_ASSIGN_OR_RETURN(impl->scene, RaycastScene::Create(mesh));
  return std::unique_ptr<RoiPlacementFinder>(new RoiPlacementFinder(std::move(impl)));
}

RoiPlacementFinder::RoiPlacementFinder(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
RoiPlacementFinder::~RoiPlacementFinder() = default;

absl::StatusOr<bool> RoiPlacementFinder::AddDetection(const Camera& camera, const Rigid3d& world_from_camera,
                                                      const DetectedQuad& detection) {
  A3D_RETURN_IF_ERROR(camera.Validate());
  if (!world_from_camera.rotation.coeffs().allFinite() || !world_from_camera.translation.allFinite()) {
    return absl::InvalidArgumentError(absl::StrFormat("frame %d: world_from_camera is not finite", detection.frame_index));
  }
  for (const Eigen::Vector2d& corner : detection.corners_px) {
    if (!corner.allFinite()) {
      return absl::InvalidArgumentError(absl::StrFormat("frame %d: roi %d has a non-finite corner", detection.frame_index,
                                                        detection.roi_id));
    }
  }
  ++impl_->stats.detections;
  const std::optional<std::array<Eigen::Vector3d, 4>> corners = impl_->Lift(camera, world_from_camera, detection);
  if (!corners) return false;
  ++impl_->stats.lifted;
  impl_->lifted.push_back(
      {impl_->stats.detections - 1, detection.roi_id, detection.part, detection.frame_index, detection.score, *corners});
  return true;
}

std::vector<RoiPlacement> RoiPlacementFinder::Placements() {
  PlacementStats& stats = impl_->stats;
  stats.clusters = stats.placements = stats.dropped_few_frames = stats.dropped_conflict = 0;
  impl_->contradicted.clear();
  impl_->few_frames.clear();
  const std::vector<Cluster> clusters = impl_->ClusterLifted();
  stats.clusters = static_cast<int64_t>(clusters.size());
  std::vector<std::pair<RoiPlacement, std::vector<int64_t>>> found;
  for (const Cluster& cluster : clusters) {
    RoiPlacement placement = PlacementOf(cluster);
    if (placement.frames < impl_->options.min_frames) {
      ++stats.dropped_few_frames;
      impl_->few_frames.push_back(std::move(placement));
      continue;
    }
    found.emplace_back(std::move(placement), DetectionsOf(cluster));
  }
  std::stable_sort(found.begin(), found.end(), [](const auto& a, const auto& b) {
    return std::make_tuple(a.first.roi_id, a.first.part, -a.first.frames) <
           std::make_tuple(b.first.roi_id, b.first.part, -b.first.frames);
  });
  std::vector<RoiPlacement> placements;
  std::vector<std::vector<int64_t>> detections;
  for (auto& [placement, ids] : found) {
    placements.push_back(std::move(placement));
    detections.push_back(std::move(ids));
  }
  impl_->DropConflicts(&placements, &detections);
  stats.placements = static_cast<int64_t>(placements.size());
  stats.contradicted_detections = static_cast<int64_t>(impl_->contradicted.size());
  return placements;
}

const std::vector<int64_t>& RoiPlacementFinder::ContradictedDetections() const { return impl_->contradicted; }

const std::vector<RoiPlacement>& RoiPlacementFinder::FewFramePlacements() const { return impl_->few_frames; }

bool AtOnePlace(const RoiPlacement& a, const RoiPlacement& b) { return SamePlace(a, b); }

std::vector<PlacementOutline> RoiPlacementFinder::Outlines(const Camera& camera, const Rigid3d& world_from_camera,
                                                           const std::vector<RoiPlacement>& placements) const {
  const Rigid3d camera_from_world = world_from_camera.Inverse();
  std::vector<PlacementOutline> outlines;
  for (size_t i = 0; i < placements.size(); ++i) {
    std::optional<PlacementOutline> outline = impl_->Outline(camera, world_from_camera, camera_from_world, placements[i]);
    if (!outline) continue;
    outline->placement = static_cast<int>(i);
    outlines.push_back(std::move(*outline));
  }
  return outlines;
}

const PlacementStats& RoiPlacementFinder::stats() const { return impl_->stats; }

}  // namespace a3d::roi

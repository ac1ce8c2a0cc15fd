#include "core/roi/roi_projection.h"

#include <algorithm>
#include <cmath>
#include <thread>
#include <utility>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/roi/roi_regions.h"
#include "core/util/status.h"

namespace a3d::roi {
namespace {

// Faces are projected in blocks of this many columns (one matrix product each), so the
// camera-frame points of a 6 M face mesh never need their own 72 MB buffer.
constexpr int kFacesPerBlock = 1 << 16;

struct Votes {
  int32_t in = 0;
  int32_t out = 0;
};

struct Box2d {
  Eigen::Vector2d min = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector2d max = Eigen::Vector2d::Constant(-std::numeric_limits<double>::infinity());
  void Extend(const Eigen::Vector2d& p) {
    min = min.cwiseMin(p);
    max = max.cwiseMax(p);
  }
  bool Contains(const Eigen::Vector2d& p) const {
    return (p.array() >= min.array()).all() && (p.array() <= max.array()).all();
  }
  bool empty() const { return (min.array() > max.array()).any(); }
};

// One ROI in one view: its polygons and their margin boxes.
struct ViewRoi {
  int roi_id = 0;
  std::vector<const std::vector<Eigen::Vector2d>*> polygons;
  std::vector<Box2d> bounds;  // of each polygon: a cheap test before the crossing count
  std::vector<Box2d> margins;
  bool Inside(const Eigen::Vector2d& p) const {
    for (size_t k = 0; k < polygons.size(); ++k) {
      if (bounds[k].Contains(p) && PointInPolygon(*polygons[k], p)) return true;
    }
    return false;
  }
  bool InMargin(const Eigen::Vector2d& p) const {
    return std::any_of(margins.begin(), margins.end(), [&](const Box2d& box) { return box.Contains(p); });
  }
};

struct Candidate {
  int face = 0;
  Eigen::Vector2d pixel;
};

absl::Status CheckRange(const char* name, double value, double low, double high) {
  if (std::isfinite(value) && value >= low && value <= high) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrFormat("RoiProjectionOptions.%s must be in [%g, %g], got %g", name, low, high, value));
}

absl::Status ValidateView(const RoiView& view) {
  const std::string name = view.name.empty() ? "view" : view.name;
  if (absl::Status status = view.camera.Validate(); !status.ok())
    return Annotate(status, absl::StrCat(name, ": camera"));
  const Rigid3d& pose = view.world_from_camera;
  if (!pose.rotation.coeffs().allFinite() || !pose.translation.allFinite()) {
    return absl::InvalidArgumentError(absl::StrCat(name, ": world_from_camera is not finite"));
  }
  if (std::abs(pose.rotation.norm() - 1.0) > 1e-6) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": world_from_camera's quaternion is not unit (norm ", pose.rotation.norm(), ")"));
  }
  for (size_t i = 0; i < view.polygons.size(); ++i) {
    const ViewPolygon& polygon = view.polygons[i];
    if (polygon.roi_id <= 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(name, ": polygon ", i, ": roi_id must be a positive ROI id, got ", polygon.roi_id));
    }
    if (polygon.polygon_px.size() < 3) {
      return absl::InvalidArgumentError(absl::StrCat(name, ": polygon ", i, " (roi ", polygon.roi_id, ") has ",
                                                     polygon.polygon_px.size(),
                                                     " vertices, a polygon needs at least 3"));
    }
    for (const Eigen::Vector2d& p : polygon.polygon_px) {
      if (!p.allFinite()) {
        return absl::InvalidArgumentError(
            absl::StrCat(name, ": polygon ", i, " (roi ", polygon.roi_id, ") has a non-finite vertex"));
      }
    }
  }
  return absl::OkStatus();
}

// The view's ROIs (polygons grouped by id) with their margin boxes.
std::vector<ViewRoi> GroupByRoi(const RoiView& view, double margin_fraction) {
  std::vector<ViewRoi> rois;
  for (const ViewPolygon& polygon : view.polygons) {
    auto it = std::find_if(rois.begin(), rois.end(), [&](const ViewRoi& r) { return r.roi_id == polygon.roi_id; });
    if (it == rois.end()) {
      rois.push_back({polygon.roi_id, {}, {}, {}});
      it = rois.end() - 1;
    }
    Box2d box;
    for (const Eigen::Vector2d& p : polygon.polygon_px) box.Extend(p);
    it->bounds.push_back(box);
    const Eigen::Vector2d grow = margin_fraction * (box.max - box.min);
    box.min -= grow;
    box.max += grow;
    it->polygons.push_back(&polygon.polygon_px);
    it->margins.push_back(box);
  }
  return rois;
}

}  // namespace

absl::Status RoiProjectionOptions::Validate() const {
  if (min_in_votes < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("RoiProjectionOptions.min_in_votes must be at least 1, got ", min_in_votes));
  }
  A3D_RETURN_IF_ERROR(CheckRange("vote_threshold", vote_threshold, 0, 1));
  A3D_RETURN_IF_ERROR(CheckRange("margin_fraction", margin_fraction, 0, 10));
  A3D_RETURN_IF_ERROR(CheckRange("occlusion_tolerance_m", occlusion_tolerance_m, 0, 10));
  A3D_RETURN_IF_ERROR(CheckRange("max_view_angle_deg", max_view_angle_deg, 0, 90));
  A3D_RETURN_IF_ERROR(CheckRange("max_distance_m", max_distance_m, 0, 1e6));
  if (min_component_faces < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("RoiProjectionOptions.min_component_faces must be at least 0, got ", min_component_faces));
  }
  A3D_RETURN_IF_ERROR(CheckRange("min_component_area_m2", min_component_area_m2, 0, 1e6));
  if (threads < 1 || threads > 256) {
    return absl::InvalidArgumentError(absl::StrCat("RoiProjectionOptions.threads must be in [1, 256], got ", threads));
  }
  return absl::OkStatus();
}

// What every face of one view is tested with.
struct ViewSetup {
  const Camera* camera = nullptr;
  const std::vector<ViewRoi>* rois = nullptr;
  Box2d any_margin;          // the union of the margin boxes
  Eigen::Matrix3f rotation;  // camera_from_world
  Eigen::Vector3f translation;
  Eigen::Vector3f centre;  // of the camera, world
  float max_distance2 = std::numeric_limits<float>::infinity();
  float min_cos = 0;
};

// One thread's share of a view: its blocks of faces, their candidates and counts. Kept from
// view to view: fresh buffers of this size cost more in page faults than the projection.
struct Slice {
  Eigen::Matrix3Xf p_camera;
  std::vector<Candidate> candidates;
  std::vector<Eigen::Vector3f> origins, directions;
  std::vector<RayHit> hits;
  int64_t faces_in_view = 0, faces_too_oblique = 0, rays_cast = 0;
};

struct RoiProjector::Impl {
  const TriangleMesh* mesh = nullptr;
  RoiProjectionOptions options;
  std::unique_ptr<RaycastScene> scene;
  Eigen::Matrix3Xf centroids;                            // 3 x faces, world
  Eigen::Matrix3Xf normals;                              // unit, world; empty when max_view_angle_deg is 90 (no test)
  std::map<int, absl::flat_hash_map<int, Votes>> votes;  // roi -> face -> votes
  RoiProjectionStats stats;
  std::vector<Slice> slices;          // one per thread
  std::vector<Candidate> candidates;  // the visible faces near a polygon, in face order

  ViewSetup Setup(const RoiView& view, const std::vector<ViewRoi>& rois) const;
  void VisibleFacesNearPolygons(const RoiView& view, const std::vector<ViewRoi>& rois);  // into `candidates`
  void FacesNearPolygons(const ViewSetup& setup, int first_face, int end_face, Slice* slice) const;
  void KeepVisible(const ViewSetup& setup, Slice* slice) const;
  void Vote(const std::vector<ViewRoi>& rois, const std::vector<Candidate>& visible);
  std::vector<int> LabelsFromVotes(RoiProjectionStats* stats) const;
  void DropSmallComponents(std::vector<int>* face_roi, RoiProjectionStats* stats) const;
};

ViewSetup RoiProjector::Impl::Setup(const RoiView& view, const std::vector<ViewRoi>& rois) const {
  ViewSetup setup;
  setup.camera = &view.camera;
  setup.rois = &rois;
  for (const ViewRoi& roi : rois) {
    for (const Box2d& box : roi.margins) {
      setup.any_margin.Extend(box.min);
      setup.any_margin.Extend(box.max);
    }
  }
  const Rigid3d camera_from_world = view.world_from_camera.Inverse();
  setup.rotation = camera_from_world.rotation.toRotationMatrix().cast<float>();
  setup.translation = camera_from_world.translation.cast<float>();
  setup.centre = view.world_from_camera.translation.cast<float>();
  if (options.max_distance_m > 0)
    setup.max_distance2 = static_cast<float>(options.max_distance_m * options.max_distance_m);
  setup.min_cos = static_cast<float>(std::cos(options.max_view_angle_deg * M_PI / 180));
  return setup;
}

// Faces [first_face, end_face) into the view: one matrix product per block of faces, then
// the projection (inline for pinhole, the camera model's otherwise), the image bounds and the
// union of the margin boxes as cheap filters before any per-polygon test.
void RoiProjector::Impl::FacesNearPolygons(const ViewSetup& setup, int first_face, int end_face, Slice* slice) const {
  const Camera& camera = *setup.camera;
  const bool pinhole = camera.model == CameraModelType::kPinhole;
  slice->candidates.clear();
  slice->p_camera.resize(3, kFacesPerBlock);  // no-op after the first view
  for (int first = first_face; first < end_face; first += kFacesPerBlock) {
    const int n = std::min(kFacesPerBlock, end_face - first);
    slice->p_camera.leftCols(n).noalias() = setup.rotation * centroids.middleCols(first, n);
    slice->p_camera.leftCols(n).colwise() += setup.translation;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3f p = slice->p_camera.col(i);
      if ((pinhole && p.z() <= 1e-6f) || p.squaredNorm() > setup.max_distance2) continue;
      Eigen::Vector2d pixel;
      if (pinhole) {
        pixel = {camera.fx * p.x() / p.z() + camera.cx, camera.fy * p.y() / p.z() + camera.cy};
      } else {
        const std::optional<Eigen::Vector2d> projected = camera.Project(p.cast<double>());
        if (!projected) continue;
        pixel = *projected;
      }
      if (!camera.IsInImage(pixel)) continue;
      ++slice->faces_in_view;
      if (!setup.any_margin.Contains(pixel)) continue;
      const std::vector<ViewRoi>& rois = *setup.rois;
      if (std::none_of(rois.begin(), rois.end(), [&](const ViewRoi& roi) { return roi.InMargin(pixel); })) continue;
      if (normals.cols() > 0) {
        const Eigen::Vector3f ray = centroids.col(first + i) - setup.centre;
        if (std::abs(normals.col(first + i).dot(ray)) < setup.min_cos * ray.norm()) {
          ++slice->faces_too_oblique;
          continue;
        }
      }
      slice->candidates.push_back({first + i, pixel});
    }
  }
}

// The slice's candidates the camera sees: the ray toward the centroid first hits the face
// itself, or something no nearer than occlusion_tolerance_m before the centroid (a neighbour
// at the same depth, a grazing miss). RaycastScene is safe to query from several threads.
void RoiProjector::Impl::KeepVisible(const ViewSetup& setup, Slice* slice) const {
  std::vector<Candidate>& candidates = slice->candidates;
  slice->origins.assign(candidates.size(), setup.centre);
  slice->directions.clear();
  for (const Candidate& candidate : candidates) {
    slice->directions.push_back(centroids.col(candidate.face) - setup.centre);
  }
  scene->CastBatch(slice->origins, slice->directions, &slice->hits);
  slice->rays_cast += static_cast<int64_t>(candidates.size());
  const float tolerance = static_cast<float>(options.occlusion_tolerance_m);
  size_t kept = 0;
  for (size_t i = 0; i < candidates.size(); ++i) {
    const RayHit& hit = slice->hits[i];
    if (!hit.hit() || hit.face_id == candidates[i].face || hit.distance_m >= slice->directions[i].norm() - tolerance) {
      candidates[kept++] = candidates[i];
    }
  }
  candidates.resize(kept);
}

// The faces are split into `threads` runs of whole blocks; the candidates are joined in face
// order, so the votes do not depend on the number of threads.
void RoiProjector::Impl::VisibleFacesNearPolygons(const RoiView& view, const std::vector<ViewRoi>& rois) {
  const ViewSetup setup = Setup(view, rois);
  const int num_faces = static_cast<int>(centroids.cols());
  const int blocks = (num_faces + kFacesPerBlock - 1) / kFacesPerBlock;
  const int threads = std::max(1, std::min(options.threads, blocks));
  slices.resize(threads);
  auto run = [&](int t) {
    const int first = std::min(num_faces, t * blocks / threads * kFacesPerBlock);
    const int end = std::min(num_faces, (t + 1) * blocks / threads * kFacesPerBlock);
    FacesNearPolygons(setup, first, end, &slices[t]);
    KeepVisible(setup, &slices[t]);
  };
  std::vector<std::thread> helpers;
  for (int t = 1; t < threads; ++t) helpers.emplace_back(run, t);
  run(0);
  for (std::thread& helper : helpers) helper.join();
  candidates.clear();
  for (Slice& slice : slices) {
    candidates.insert(candidates.end(), slice.candidates.begin(), slice.candidates.end());
    stats.faces_in_view += std::exchange(slice.faces_in_view, 0);
    stats.faces_too_oblique += std::exchange(slice.faces_too_oblique, 0);
    stats.rays_cast += std::exchange(slice.rays_cast, 0);
  }
  stats.faces_visible += static_cast<int64_t>(candidates.size());
}

// At most one vote per face, ROI and view: "in" inside any of the ROI's polygons, else "out"
// inside any of their margin boxes.
void RoiProjector::Impl::Vote(const std::vector<ViewRoi>& rois, const std::vector<Candidate>& visible) {
  for (const ViewRoi& roi : rois) {
    absl::flat_hash_map<int, Votes>& roi_votes = votes[roi.roi_id];
    for (const Candidate& candidate : visible) {
      if (roi.Inside(candidate.pixel)) {
        ++roi_votes[candidate.face].in;
      } else if (roi.InMargin(candidate.pixel)) {
        ++roi_votes[candidate.face].out;
      }
    }
  }
}

RoiProjector::RoiProjector(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
RoiProjector::~RoiProjector() = default;

absl::StatusOr<std::unique_ptr<RoiProjector>> RoiProjector::Create(const TriangleMesh& mesh,
                                                                   const RoiProjectionOptions& options) {
  A3D_RETURN_IF_ERROR(options.Validate());
  A3D_RETURN_IF_ERROR(ValidateMesh(mesh));
  auto impl = std::make_unique<Impl>();
  impl->mesh = &mesh;
  impl->options = options;
  A3D_ASSIGN_OR_RETURN(impl->scene, RaycastScene::Create(mesh));
  impl->centroids.resize(3, static_cast<Eigen::Index>(mesh.faces.size()));
  for (int face = 0; face < static_cast<int>(mesh.faces.size()); ++face) {
    impl->centroids.col(face) = FaceCentroid(mesh, face).cast<float>();
  }
  if (options.max_view_angle_deg < 90) {
    impl->normals.resize(3, static_cast<Eigen::Index>(mesh.faces.size()));
    for (int face = 0; face < static_cast<int>(mesh.faces.size()); ++face)
      impl->normals.col(face) = FaceNormal(mesh, face);
  }
  return std::unique_ptr<RoiProjector>(new RoiProjector(std::move(impl)));
}

absl::Status RoiProjector::AddView(const RoiView& view) {
  A3D_RETURN_IF_ERROR(ValidateView(view));
  ++impl_->stats.views;
  impl_->stats.polygons += static_cast<int>(view.polygons.size());
  if (view.polygons.empty()) return absl::OkStatus();
  const std::vector<ViewRoi> rois = GroupByRoi(view, impl_->options.margin_fraction);
  for (const ViewRoi& roi : rois) {
    RoiVoteStats& roi_stats = impl_->stats.per_roi[roi.roi_id];
    ++roi_stats.views;
    roi_stats.polygons += static_cast<int>(roi.polygons.size());
  }
  impl_->VisibleFacesNearPolygons(view, rois);
  impl_->Vote(rois, impl_->candidates);
  return absl::OkStatus();
}

// Accepted faces (enough in-votes, a high enough share); a face accepted by several ROIs goes
// to the one with most in-votes (then the higher share, then the lower id).
std::vector<int> RoiProjector::Impl::LabelsFromVotes(RoiProjectionStats* stats) const {
  struct Claim {
    int roi_id = -1;
    int32_t in = 0;
    double share = 0;
  };
  absl::flat_hash_map<int, Claim> claims;
  std::vector<uint8_t> voted(mesh->faces.size(), 0);
  for (const auto& [roi_id, roi_votes] : votes) {
    RoiVoteStats& roi_stats = stats->per_roi[roi_id];
    for (const auto& [face, v] : roi_votes) {
      voted[face] = 1;
      roi_stats.faces_in_voted += v.in > 0;
      roi_stats.faces_out_voted += v.out > 0;
      roi_stats.in_votes += v.in;
      roi_stats.out_votes += v.out;
      const double share = static_cast<double>(v.in) / (v.in + v.out);
      if (v.in < options.min_in_votes || share < options.vote_threshold) continue;
      ++roi_stats.faces_accepted;
      Claim& claim = claims[face];
      const bool better = claim.roi_id < 0 || v.in > claim.in || (v.in == claim.in && share > claim.share);
      if (claim.roi_id >= 0) ++stats->per_roi[better ? claim.roi_id : roi_id].faces_lost_to_other_rois;
      if (better) claim = {roi_id, v.in, share};
    }
  }
  stats->faces_voted = std::count(voted.begin(), voted.end(), 1);
  std::vector<int> face_roi(mesh->faces.size(), -1);
  for (const auto& [face, claim] : claims) face_roi[face] = claim.roi_id;
  return face_roi;
}

void RoiProjector::Impl::DropSmallComponents(std::vector<int>* face_roi, RoiProjectionStats* stats) const {
  if (options.min_component_faces <= 0 && options.min_component_area_m2 <= 0) return;
  std::map<int, std::vector<int>> faces_by_roi;
  for (int face = 0; face < static_cast<int>(face_roi->size()); ++face) {
    if ((*face_roi)[face] >= 0) faces_by_roi[(*face_roi)[face]].push_back(face);
  }
  for (const auto& [roi_id, faces] : faces_by_roi) {
    for (const std::vector<int>& component : ConnectedComponents(*mesh, faces)) {
      if (static_cast<int>(component.size()) >= options.min_component_faces &&
          FacesArea(*mesh, component) >= options.min_component_area_m2) {
        continue;
      }
      for (const int face : component) (*face_roi)[face] = -1;
      stats->per_roi[roi_id].faces_in_dropped_components += static_cast<int64_t>(component.size());
    }
  }
}

absl::StatusOr<RoiProjectionResult> RoiProjector::Finish(const std::vector<ManualRoi3d>& manual) const {
  std::vector<std::vector<int>> manual_faces;
  for (const ManualRoi3d& roi : manual) {
    A3D_ASSIGN_OR_RETURN(std::vector<int> faces, FacesOfManualRoi(*impl_->mesh, roi));
    manual_faces.push_back(std::move(faces));
  }
  // The votes stay as they are (more views may follow); the statistics are a copy.
  RoiProjectionResult result;
  RoiProjectionStats stats = impl_->stats;
  result.face_roi = impl_->LabelsFromVotes(&stats);
  impl_->DropSmallComponents(&result.face_roi, &stats);
  for (const int roi_id : result.face_roi) {
    if (roi_id >= 0) ++stats.per_roi[roi_id].faces_automatic;
  }
  std::vector<uint8_t> manual_cover(result.face_roi.size(), 0);
  for (size_t i = 0; i < manual.size(); ++i) {
    stats.per_roi[manual[i].roi_id];  // listed even when it covers no face
    for (const int face : manual_faces[i]) {
      result.face_roi[face] = manual[i].roi_id;
      manual_cover[face] = 1;
    }
  }
  for (size_t face = 0; face < result.face_roi.size(); ++face) {
    if (manual_cover[face]) ++stats.per_roi[result.face_roi[face]].faces_manual;
  }
  result.rois = SummarizeRois(*impl_->mesh, result.face_roi);
  result.stats = std::move(stats);
  return result;
}

}  // namespace a3d::roi

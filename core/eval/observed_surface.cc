#include "core/eval/observed_surface.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <mutex>
#include <optional>
#include <thread>

#include "absl/strings/str_cat.h"
#include "core/util/status.h"

namespace a3d {
namespace {

// Cell coordinates are packed into 21 bits each, offset so that negative ones fit.
constexpr int64_t kKeyBits = 21;
constexpr int64_t kKeyOffset = int64_t{1} << (kKeyBits - 1);
constexpr int64_t kMaxCellCoordinate = kKeyOffset - 2;  // room for the +-1 neighbours

struct Cell {
  int64_t x, y, z;
};

std::optional<Cell> CellOf(const Eigen::Vector3f& p_world, double cell_size_m) {
  const Cell cell{static_cast<int64_t>(std::floor(p_world.x() / cell_size_m)),
                  static_cast<int64_t>(std::floor(p_world.y() / cell_size_m)),
                  static_cast<int64_t>(std::floor(p_world.z() / cell_size_m))};
  for (const int64_t c : {cell.x, cell.y, cell.z}) {
    if (c < -kMaxCellCoordinate || c > kMaxCellCoordinate) return std::nullopt;
  }
  return cell;
}

uint64_t KeyOf(int64_t x, int64_t y, int64_t z) {
  return (static_cast<uint64_t>(x + kKeyOffset) << (2 * kKeyBits)) |
         (static_cast<uint64_t>(y + kKeyOffset) << kKeyBits) | static_cast<uint64_t>(z + kKeyOffset);
}

// A thread's marked cells. Neighbouring pixels mostly mark the cells just marked, so a
// small table of recent keys skips most repeated inserts into the set.
struct CellMarks {
  absl::flat_hash_set<uint64_t> cells;
  std::array<uint64_t, 256> recent;
  CellMarks() { recent.fill(~uint64_t{0}); }  // never a key: keys use 63 bits
  void Insert(uint64_t key) {
    uint64_t& slot = recent[(key * 0x9E3779B97F4A7C15ull) >> 56];
    if (slot == key) return;
    slot = key;
    cells.insert(key);
  }
};

std::vector<Eigen::Vector3f> UnitFaceNormals(const RaycastScene& scene) {
  const std::vector<Eigen::Vector3f>& vertices = scene.vertices();
  std::vector<Eigen::Vector3f> normals;
  normals.reserve(scene.faces().size());
  for (const Eigen::Vector3i& face : scene.faces()) {
    const Eigen::Vector3f n = (vertices[face[1]] - vertices[face[0]]).cross(vertices[face[2]] - vertices[face[0]]);
    const float length = n.norm();
    normals.push_back(length > 0 ? Eigen::Vector3f(n / length) : Eigen::Vector3f::Zero());
  }
  return normals;
}

// Unit camera-frame rays through the pixel centres (integer coordinates, as a3d-sim's
// renderer casts them); pixels whose undistortion fails are left out.
std::vector<Eigen::Vector3f> PixelRays(const Camera& camera) {
  std::vector<Eigen::Vector3f> rays;
  rays.reserve(static_cast<size_t>(camera.width) * camera.height);
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      const std::optional<Eigen::Vector3d> ray = camera.PixelToRay({x, y});
      if (ray && ray->z() > 0) rays.push_back(ray->cast<float>());
    }
  }
  return rays;
}

struct FrameCaster {
  const RaycastScene& scene;
  const std::vector<Eigen::Vector3f>& face_normals;
  const std::vector<Eigen::Vector3f>& rays_camera;
  const ObservedSurfaceOptions& options;
  double focal_px;

  // Marks the cells of the disk of `radius_m` around `hit_world` in the surface's tangent
  // plane (unit `normal`), sampled at half a cell (the hit alone when the disk is smaller),
  // each point with the cells half a cell before and behind it along the normal: a surface
  // lying on a cell boundary (walls at x = 0) then has both layers of cells marked.
  bool MarkFootprint(const Eigen::Vector3f& hit_world, const Eigen::Vector3f& normal, double radius_m,
                     CellMarks* cells) const {
    const double step_m = 0.5 * options.cell_size_m;
    const int reach = static_cast<int>(std::floor(radius_m / step_m));
    const Eigen::Vector3f u = normal.unitOrthogonal(), v = normal.cross(u);
    for (int j = -reach; j <= reach; ++j) {
      for (int i = -reach; i <= reach; ++i) {
        if (i * i + j * j > reach * reach) continue;
        const Eigen::Vector3f p_world = hit_world + static_cast<float>(step_m) * (static_cast<float>(i) * u + static_cast<float>(j) * v);
        for (const float along_normal : {-1.0f, 0.0f, 1.0f}) {
          const std::optional<Cell> cell = CellOf(p_world + along_normal * static_cast<float>(step_m) * normal, options.cell_size_m);
          if (!cell) return false;
          cells->Insert(KeyOf(cell->x, cell->y, cell->z));
        }
      }
    }
    return true;
  }

  // Marks the cells of the frame's depth returns in `cells`; false when a hit lies outside
  // the key range.
  bool Cast(const Rigid3d& world_from_camera, CellMarks* cells,
            int64_t* depth_returns, std::vector<Eigen::Vector3f>* origins,
            std::vector<Eigen::Vector3f>* directions, std::vector<RayHit>* hits) const {
    const Eigen::Matrix3f world_from_camera_rotation = world_from_camera.rotation.toRotationMatrix().cast<float>();
    const Eigen::Vector3f origin_world = world_from_camera.translation.cast<float>();
    origins->assign(rays_camera.size(), origin_world);
    directions->resize(rays_camera.size());
    for (size_t i = 0; i < rays_camera.size(); ++i) (*directions)[i] = world_from_camera_rotation * rays_camera[i];
    scene.CastBatch(*origins, *directions, hits);
    for (size_t i = 0; i < hits->size(); ++i) {
      const RayHit& hit = (*hits)[i];
      if (!hit.hit()) continue;
      const double z_m = hit.distance_m * rays_camera[i].z();
      if (z_m < options.min_range_m || z_m > options.max_range_m) continue;
      const double cos_incidence = std::abs(face_normals[hit.face_id].dot((*directions)[i]));
      if (cos_incidence < options.grazing_cos_min) continue;
      const Eigen::Vector3f hit_world = origin_world + hit.distance_m * (*directions)[i];
      // The pixel's footprint on the surface: half a pixel diagonal at depth z, stretched
      // by the incidence. Marking the cells it reaches (not just the hit's) tiles the seen
      // surface without gaps where the pixels land farther apart than a cell.
      const double footprint_radius_m = 0.5 * std::sqrt(2.0) * z_m / (focal_px * cos_incidence);
      if (!MarkFootprint(hit_world, face_normals[hit.face_id], footprint_radius_m, cells)) return false;
      ++*depth_returns;
    }
    return true;
  }
};

}  // namespace

absl::Status ObservedSurfaceOptions::Validate() const {
  if (!(min_range_m >= 0.0) || !(max_range_m > min_range_m)) {
    return absl::InvalidArgumentError(absl::StrCat("observed surface: the depth range must satisfy 0 <= min_range_m < max_range_m, got [",
                                                   min_range_m, ", ", max_range_m, "] m"));
  }
  if (!(grazing_cos_min >= 0.0 && grazing_cos_min <= 1.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("observed surface: grazing_cos_min must be in [0, 1], got ", grazing_cos_min));
  }
  if (frame_stride < 1) {
    return absl::InvalidArgumentError(absl::StrCat("observed surface: frame_stride must be >= 1, got ", frame_stride));
  }
  if (!(cell_size_m > 0.0)) {
    return absl::InvalidArgumentError(absl::StrCat("observed surface: cell_size_m must be > 0, got ", cell_size_m));
  }
  return absl::OkStatus();
}

absl::StatusOr<ObservedSurface> ObservedSurface::FromScan(const RaycastScene& truth_scene,
                                                          const Camera& camera,
                                                          const std::vector<Rigid3d>& world_from_camera,
                                                          const ObservedSurfaceOptions& options) {
  A3D_RETURN_IF_ERROR(options.Validate());
  A3D_RETURN_IF_ERROR(Annotate(camera.Validate(), "observed surface: scan camera"));
  const std::vector<Eigen::Vector3f> face_normals = UnitFaceNormals(truth_scene);
  const std::vector<Eigen::Vector3f> rays_camera = PixelRays(camera);
  const FrameCaster caster{truth_scene, face_normals, rays_camera, options, std::abs(camera.fx)};

  std::vector<size_t> frames;
  for (size_t k = 0; k < world_from_camera.size(); k += options.frame_stride) frames.push_back(k);
  int threads = options.threads > 0 ? options.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  threads = std::clamp(threads, 1, std::max<int>(1, static_cast<int>(frames.size())));

  // Each thread marks its own set (no locking per hit); the sets are merged at the end.
  std::vector<CellMarks> thread_cells(threads);
  std::vector<int64_t> thread_returns(threads, 0);
  // Contiguous runs of frames per thread: a scan walks through the place, so each thread's
  // cells are mostly its own and the sets, merged at the end, overlap little.
  std::atomic<bool> out_of_range{false};
  const auto work = [&](int t) {
    std::vector<Eigen::Vector3f> origins, directions;
    std::vector<RayHit> hits;
    const size_t begin = frames.size() * t / threads, end = frames.size() * (t + 1) / threads;
    for (size_t i = begin; i < end && !out_of_range; ++i) {
      if (!caster.Cast(world_from_camera[frames[i]], &thread_cells[t], &thread_returns[t], &origins, &directions, &hits)) {
        out_of_range = true;
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work, t);
  work(0);
  for (std::thread& thread : pool) thread.join();
  if (out_of_range) {
    return absl::OutOfRangeError(absl::StrCat("observed surface: a depth return lies more than ",
                                              kMaxCellCoordinate * options.cell_size_m,
                                              " m from the origin along an axis; the cell grid cannot hold it"));
  }

  ObservedSurface observed;
  observed.cell_size_m_ = options.cell_size_m;
  observed.frames_cast_ = static_cast<int64_t>(frames.size());
  for (int t = 0; t < threads; ++t) {
    observed.depth_returns_ += thread_returns[t];
    if (observed.cells_.empty()) {
      observed.cells_ = std::move(thread_cells[t].cells);
    } else {
      observed.cells_.insert(thread_cells[t].cells.begin(), thread_cells[t].cells.end());
    }
    thread_cells[t].cells = {};
  }
  return observed;
}

bool ObservedSurface::Observed(const Eigen::Vector3f& p_world) const {
  const std::optional<Cell> cell = CellOf(p_world, cell_size_m_);
  return cell && cells_.contains(KeyOf(cell->x, cell->y, cell->z));
}

}  // namespace a3d

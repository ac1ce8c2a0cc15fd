#include "core/fusion/tsdf_integrator.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <optional>
#include <thread>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <Eigen/Geometry>

#include "absl/strings/str_cat.h"
#include "core/fusion/block_store.h"
#include "core/util/status.h"

namespace a3d::fusion::internal {
namespace {

constexpr int kBlocksPerTask = 8;  // blocks a thread takes at a time

bool SameCamera(const Camera& a, const Camera& b) {
  return a.model == b.model && a.width == b.width && a.height == b.height && a.fx == b.fx &&
         a.fy == b.fy && a.cx == b.cx && a.cy == b.cy && a.distortion == b.distortion;
}

// Colour mean += rate * (observation - mean), in 16-bit fixed point (rounded half up):
// integer arithmetic is cheaper than float conversions here. rate 0 leaves it unchanged.
inline void BlendColor(TsdfVoxel& voxel, const uint8_t* rgb, float rate) {
  const int rate_q16 = static_cast<int>(rate * 65536.0f + 0.5f);
  for (int c = 0; c < 3; ++c) {
    const int mean = voxel.rgb[c];
    voxel.rgb[c] = static_cast<uint8_t>(mean + (((rgb[c] - mean) * rate_q16 + 32768) >> 16));
  }
}

// Running weighted average, the weight capped at max_weight, written as
// mean += w (observation - mean) / (weight + w) like the pinhole loop.
template <bool kColor>
inline void Fuse(TsdfVoxel& voxel, float tsdf, const uint8_t* rgb, float observation_weight, float max_weight) {
  const float rate = observation_weight / (voxel.weight + observation_weight);
  voxel.tsdf += rate * (tsdf - voxel.tsdf);
  if constexpr (kColor) BlendColor(voxel, rgb, rate);
  voxel.weight = std::min(voxel.weight + observation_weight, max_weight);
}

// What ProjectRow needs of a block row and the camera (floats, for the hot loop).
struct RowProjection {
  float row_x = 0, row_y = 0, row_z = 0;  // camera-frame centre of the row's voxel 0
  float sx = 0, sy = 0, sz = 0;           // camera-frame step from one voxel to the next in x
  float fx = 0, fy = 0, cx = 0, cy = 0;
  int width = 0;
  float u_end = 0, v_end = 0;  // width - 0.5, height - 0.5
  float min_z = 0, max_z = 0;
};

}  // namespace

absl::Status TsdfIntegrator::Prepare(const features::DepthImage& depth, const RgbImage* rgb,
                                     const Camera& camera, const Rigid3d& world_from_camera) {
  A3D_RETURN_IF_ERROR(Annotate(camera.Validate(), "TsdfVolume::Integrate"));
  if (depth.width != camera.width || depth.height != camera.height ||
      depth.depth_m.size() != static_cast<size_t>(depth.width) * depth.height) {
    return absl::InvalidArgumentError(absl::StrCat(
        "TsdfVolume::Integrate: depth image is ", depth.width, "x", depth.height, " with ",
        depth.depth_m.size(), " values, the camera is ", camera.width, "x", camera.height));
  }
  if (rgb != nullptr && (rgb->width != camera.width || rgb->height != camera.height ||
                         rgb->rgb.size() != 3 * static_cast<size_t>(rgb->width) * rgb->height)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "TsdfVolume::Integrate: colour image is ", rgb->width, "x", rgb->height, " with ",
        rgb->rgb.size(), " bytes, the camera is ", camera.width, "x", camera.height));
  }
  if (!world_from_camera.rotation.coeffs().allFinite() ||
      !world_from_camera.translation.allFinite()) {
    return absl::InvalidArgumentError("TsdfVolume::Integrate: world_from_camera is not finite");
  }
  frame_.depth = &depth;
  frame_.rgb = rgb;
  frame_.camera = &camera;
  frame_.pinhole = camera.model == CameraModelType::kPinhole ||
                   (camera.model == CameraModelType::kOpenCvRadTan &&
                    std::all_of(camera.distortion.begin(), camera.distortion.end(), [](double k) { return k == 0; }));
  // The fast loop computes pixel indices in float: exact below 2^24 pixels.
  frame_.pinhole = frame_.pinhole && static_cast<int64_t>(camera.width) * camera.height < (int64_t{1} << 24);
  frame_.world_from_camera_rotation = world_from_camera.rotation.normalized().toRotationMatrix();
  frame_.camera_centre_world = world_from_camera.translation;
  frame_.camera_from_world_rotation = frame_.world_from_camera_rotation.transpose();
  frame_.camera_from_world_translation =
      -(frame_.camera_from_world_rotation * world_from_camera.translation);
  if (rays_.empty() || !SameCamera(camera, rays_camera_)) PrepareRays(camera);
  PrepareTilesAndBand();
  return absl::OkStatus();
}

void TsdfIntegrator::PrepareRays(const Camera& camera) {
  rays_.resize(static_cast<size_t>(camera.width) * camera.height);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      Eigen::Vector3f& ray = rays_[static_cast<size_t>(v) * camera.width + u];
      const std::optional<Eigen::Vector3d> unprojected = camera.Unproject(Eigen::Vector2d(u, v), 1.0);
      ray = unprojected ? unprojected->cast<float>() : Eigen::Vector3f(nan, nan, nan);
    }
  }
  rays_camera_ = camera;
}

// Conservative: the box of the block's voxel centres, projected, against the depth tiles.
bool TsdfIntegrator::MayUpdate(const BlockIndex& index) const {
  const int n = options_.block_voxels;
  const double voxel = options_.voxel_size_m;
  // The box of the voxel centres, the points the update samples.
  const Eigen::Vector3d low = ((index * n).cast<double>().array() + 0.5).matrix() * voxel;
  const double extent = (n - 1) * voxel;
  Eigen::Vector3d corners_camera[8];
  double min_z = std::numeric_limits<double>::infinity(), max_z = -min_z;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3d corner = low + extent * Eigen::Vector3d(c & 1, (c >> 1) & 1, (c >> 2) & 1);
    corners_camera[c] = frame_.camera_from_world_rotation * corner + frame_.camera_from_world_translation;
    min_z = std::min(min_z, corners_camera[c].z());
    max_z = std::max(max_z, corners_camera[c].z());
  }
  if (max_z < kMinZ || min_z > options_.max_depth_m + options_.truncation_m) return false;
  if (min_z < kMinZ) return true;  // straddles the image plane: its projection is unbounded
  const Camera& camera = *frame_.camera;
  Eigen::Array2d min_px(std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity());
  Eigen::Array2d max_px = -min_px;
  for (const Eigen::Vector3d& p : corners_camera) {
    Eigen::Array2d pixel;
    if (frame_.pinhole) {
      pixel = Eigen::Array2d(camera.fx * p.x() / p.z() + camera.cx, camera.fy * p.y() / p.z() + camera.cy);
    } else {
      const std::optional<Eigen::Vector2d> projected = camera.Project(p);
      if (!projected) return true;
      pixel = projected->array();
    }
    min_px = min_px.min(pixel);
    max_px = max_px.max(pixel);
  }
  if (!frame_.pinhole) {
    // Distortion bends the box's edges: widen its hull generously, and do not use the tiles.
    const Eigen::Array2d margin = 0.5 * (max_px - min_px) + 2.0;
    min_px -= margin;
    max_px += margin;
    return max_px.x() >= -0.5 && max_px.y() >= -0.5 && min_px.x() < camera.width - 0.5 &&
           min_px.y() < camera.height - 0.5;
  }
  return PixelBoxMayUpdate(min_z, min_px, max_px);
}

// Whether a block whose voxel centres project into [min_px, max_px] (all at z >= min_z) can
// meet a valid depth d with z <= d + truncation.
bool TsdfIntegrator::PixelBoxMayUpdate(double min_z, const Eigen::Array2d& min_px,
                                       const Eigen::Array2d& max_px) const {
  const int width = frame_.depth->width, height = frame_.depth->height;
  // Nearest pixels, one more each side for float rounding in the update; clamped before
  // the conversion so that huge values cannot overflow.
  const auto first = [](double p, int size) { return static_cast<int>(std::clamp(std::floor(p + 0.5) - 1, -1.0, double(size))); };
  const auto last = [](double p, int size) { return static_cast<int>(std::clamp(std::floor(p + 0.5) + 1, -1.0, double(size))); };
  const int x0 = std::max(0, first(min_px.x(), width)), x1 = std::min(width - 1, last(max_px.x(), width));
  const int y0 = std::max(0, first(min_px.y(), height)), y1 = std::min(height - 1, last(max_px.y(), height));
  if (x0 > x1 || y0 > y1) return false;
  float max_depth = 0;
  for (int ty = y0 / kDepthTile; ty <= y1 / kDepthTile; ++ty) {
    const float* tiles = tile_max_depth_.data() + static_cast<size_t>(ty) * tiles_x_;
    for (int tx = x0 / kDepthTile; tx <= x1 / kDepthTile; ++tx) max_depth = std::max(max_depth, tiles[tx]);
  }
  return max_depth > 0 && min_z <= max_depth + options_.truncation_m;
}

void TsdfIntegrator::Update(std::vector<BlockWork>& work, int threads) const {
  std::atomic<size_t> next{0};
  const auto run = [&] {
    for (size_t begin; (begin = next.fetch_add(kBlocksPerTask)) < work.size();) {
      const size_t end = std::min(work.size(), begin + kBlocksPerTask);
      for (size_t i = begin; i < end; ++i) work[i].changed = UpdateBlock(work[i].index, work[i].voxels);
    }
  };
  const int helpers = static_cast<int>(
      std::min<size_t>(threads - 1, (work.size() + kBlocksPerTask - 1) / kBlocksPerTask));
  std::vector<std::thread> pool;
  pool.reserve(std::max(0, helpers));
  for (int t = 0; t < helpers; ++t) pool.emplace_back(run);
  run();
  for (std::thread& thread : pool) thread.join();
}

bool TsdfIntegrator::UpdateBlock(const BlockIndex& index, TsdfVoxel* voxels) const {
  if (!frame_.pinhole) return UpdateBlockGeneric(index, voxels);
  return frame_.rgb != nullptr ? UpdateBlockPinhole<true>(index, voxels)
                               : UpdateBlockPinhole<false>(index, voxels);
}

namespace {

// The nearest pixel (or -1 when none) and z of `count` voxels of a row, starting at
// `first`; SSE2 (part of x86-64) for four voxels at a time, with the scalar code's exact
// operations so that both give the same bits.
// Inlined so that the compiler hoists the constants out of the block's row loops.
[[gnu::always_inline]] inline void ProjectRow(const RowProjection& r, int first, int count, int* pixel_of, float* z_of) {
  int i = first;
#if defined(__SSE2__)
  const __m128 lanes = _mm_setr_ps(0, 1, 2, 3);
  const __m128 row_x = _mm_set1_ps(r.row_x), row_y = _mm_set1_ps(r.row_y), row_z = _mm_set1_ps(r.row_z);
  const __m128 sx = _mm_set1_ps(r.sx), sy = _mm_set1_ps(r.sy), sz = _mm_set1_ps(r.sz);
  const __m128 fx = _mm_set1_ps(r.fx), fy = _mm_set1_ps(r.fy), cx = _mm_set1_ps(r.cx), cy = _mm_set1_ps(r.cy);
  const __m128 one = _mm_set1_ps(1.0f), half = _mm_set1_ps(0.5f), low = _mm_set1_ps(-0.5f);
  const __m128 u_end = _mm_set1_ps(r.u_end), v_end = _mm_set1_ps(r.v_end);
  const __m128 min_z = _mm_set1_ps(r.min_z), max_z = _mm_set1_ps(r.max_z);
  const __m128 width = _mm_set1_ps(static_cast<float>(r.width));
  const __m128i none = _mm_set1_epi32(-1);
  for (; i + 4 <= first + count; i += 4) {
    const __m128 index = _mm_add_ps(_mm_set1_ps(static_cast<float>(i)), lanes);
    const __m128 z = _mm_add_ps(row_z, _mm_mul_ps(sz, index));
    const __m128 inv_z = _mm_div_ps(one, z);
    const __m128 u = _mm_add_ps(_mm_mul_ps(_mm_mul_ps(fx, _mm_add_ps(row_x, _mm_mul_ps(sx, index))), inv_z), cx);
    const __m128 v = _mm_add_ps(_mm_mul_ps(_mm_mul_ps(fy, _mm_add_ps(row_y, _mm_mul_ps(sy, index))), inv_z), cy);
    const __m128 in_view = _mm_and_ps(
        _mm_and_ps(_mm_and_ps(_mm_cmpge_ps(z, min_z), _mm_cmple_ps(z, max_z)),
                   _mm_and_ps(_mm_cmpge_ps(u, low), _mm_cmplt_ps(u, u_end))),
        _mm_and_ps(_mm_cmpge_ps(v, low), _mm_cmplt_ps(v, v_end)));
    // max/min return their second operand for NaN: the clamp is total.
    const __m128i ui = _mm_cvttps_epi32(_mm_add_ps(_mm_min_ps(_mm_max_ps(u, low), u_end), half));
    const __m128i vi = _mm_cvttps_epi32(_mm_add_ps(_mm_min_ps(_mm_max_ps(v, low), v_end), half));
    // vi * width + ui in float: exact below 2^24 pixels (checked by the caller).
    const __m128i pixel = _mm_cvttps_epi32(_mm_add_ps(_mm_mul_ps(_mm_cvtepi32_ps(vi), width), _mm_cvtepi32_ps(ui)));
    const __m128i mask = _mm_castps_si128(in_view);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(pixel_of + i),
                     _mm_or_si128(_mm_and_si128(mask, pixel), _mm_andnot_si128(mask, none)));
    _mm_storeu_ps(z_of + i, z);
  }
#endif
  for (; i < first + count; ++i) {
    const float index = static_cast<float>(i);
    const float z = r.row_z + r.sz * index;
    const float inv_z = 1.0f / z;
    const float u = r.fx * (r.row_x + r.sx * index) * inv_z + r.cx;
    const float v = r.fy * (r.row_y + r.sy * index) * inv_z + r.cy;
    const bool in_view = z >= r.min_z && z <= r.max_z && u >= -0.5f && u < r.u_end && v >= -0.5f && v < r.v_end;
    // Clamped first (NaN included): converting an out-of-range float to int is undefined.
    const int ui = static_cast<int>((u < r.u_end ? (u > -0.5f ? u : -0.5f) : r.u_end) + 0.5f);
    const int vi = static_cast<int>((v < r.v_end ? (v > -0.5f ? v : -0.5f) : r.v_end) + 0.5f);
    pixel_of[i] = in_view ? vi * r.width + ui : -1;
    z_of[i] = z;
  }
}

}  // namespace

// The hot loop. Voxel centres are stepped in the camera frame (float) and projected with the
// pinhole model a row of voxels at a time; then each voxel's observation (nearest pixel's
// projective distance d - z) is fused. Rows without any observation are skipped; in the
// others every voxel is rewritten without branches (an unobserved one with rate 0), because
// the skip tests are too unpredictable for the branch predictor. The clean depth (0 where
// invalid) keeps NaN out of the arithmetic. Everything read is copied into locals first, so
// the stores into voxels force no reloads.
template <bool kColor>
bool TsdfIntegrator::UpdateBlockPinhole(const BlockIndex& index, TsdfVoxel* voxels) const {
  constexpr int kMaxRow = 32;  // TsdfOptions::block_voxels <= 32
  const int n = options_.block_voxels;
  const double voxel = options_.voxel_size_m;
  const Eigen::Vector3d origin_world = ((index * n).cast<double>().array() + 0.5).matrix() * voxel;
  const Eigen::Vector3f origin = (frame_.camera_from_world_rotation * origin_world +
                                  frame_.camera_from_world_translation).cast<float>();
  const Eigen::Matrix3f step = (frame_.camera_from_world_rotation * voxel).cast<float>();
  const Camera& camera = *frame_.camera;
  RowProjection projection;
  projection.fx = static_cast<float>(camera.fx);
  projection.fy = static_cast<float>(camera.fy);
  projection.cx = static_cast<float>(camera.cx);
  projection.cy = static_cast<float>(camera.cy);
  projection.width = camera.width;
  projection.u_end = camera.width - 0.5f;
  projection.v_end = camera.height - 0.5f;
  projection.sx = step(0, 0);
  projection.sy = step(1, 0);
  projection.sz = step(2, 0);
  const float truncation = static_cast<float>(options_.truncation_m);
  projection.min_z = static_cast<float>(kMinZ);
  projection.max_z = static_cast<float>(options_.max_depth_m) + truncation;
  const float* depth = clean_depth_.data();
  const float* pixel_weight = pixel_weight_.data();
  const uint8_t* rgb = kColor ? frame_.rgb->rgb.data() : nullptr;
  const float inv_truncation = 1.0f / truncation;
  const float max_weight = options_.max_weight;
  int pixel_of[kMaxRow];
  float z_of[kMaxRow];
  float sdf_of[kMaxRow];
  bool changed = false;
  for (int k = 0; k < n; ++k) {
    for (int j = 0; j < n; ++j) {
      const Eigen::Vector3f row = origin + step.col(1) * static_cast<float>(j) + step.col(2) * static_cast<float>(k);
      projection.row_x = row.x();
      projection.row_y = row.y();
      projection.row_z = row.z();
      ProjectRow(projection, 0, n, pixel_of, z_of);
      int observed_count = 0;
      for (int i = 0; i < n; ++i) {
        const int pixel = pixel_of[i] < 0 ? 0 : pixel_of[i];
        const float d = depth[pixel];
        const float sdf = d - z_of[i];
        const bool observed = pixel_of[i] >= 0 && d > 0 && sdf >= -truncation;
        pixel_of[i] = observed ? pixel : -1;
        sdf_of[i] = sdf;
        observed_count += observed;
      }
      if (observed_count == 0) continue;
      changed = true;
      TsdfVoxel* out = voxels + (static_cast<size_t>(k) * n + j) * n;
      for (int i = 0; i < n; ++i) {
        const bool observed = pixel_of[i] >= 0;
        TsdfVoxel& v = out[i];
        const float weight = v.weight;
        // Unobserved: w = 0 and rate 0 / (weight + 1) = 0 (never 0 / 0).
        const float w = observed ? pixel_weight[pixel_of[i]] : 0.0f;
        const float rate = w / (weight + w + (observed ? 0.0f : 1.0f));
        v.tsdf += rate * (std::min(1.0f, sdf_of[i] * inv_truncation) - v.tsdf);
        if constexpr (kColor) {
          BlendColor(v, rgb + 3 * static_cast<size_t>(observed ? pixel_of[i] : 0), rate);
        }
        v.weight = std::min(weight + w, max_weight);
      }
    }
  }
  return changed;
}

// Distorted cameras: the camera's own projection per voxel (slow, but any model).
bool TsdfIntegrator::UpdateBlockGeneric(const BlockIndex& index, TsdfVoxel* voxels) const {
  const int n = options_.block_voxels;
  const double voxel = options_.voxel_size_m;
  const Camera& camera = *frame_.camera;
  const float truncation = static_cast<float>(options_.truncation_m);
  bool changed = false;
  for (int k = 0; k < n; ++k) {
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < n; ++i) {
        const Eigen::Vector3d p_world = ((index * n + Eigen::Vector3i(i, j, k)).cast<double>().array() + 0.5).matrix() * voxel;
        const Eigen::Vector3d p = frame_.camera_from_world_rotation * p_world + frame_.camera_from_world_translation;
        if (p.z() < kMinZ || p.z() > options_.max_depth_m + options_.truncation_m) continue;
        const std::optional<Eigen::Vector2d> pixel = camera.Project(p);
        if (!pixel || !camera.IsInImage(*pixel)) continue;
        const size_t at = static_cast<size_t>(std::floor(pixel->y() + 0.5)) * camera.width +
                          static_cast<size_t>(std::floor(pixel->x() + 0.5));
        const float d = clean_depth_[at];
        if (d <= 0) continue;
        const float sdf = d - static_cast<float>(p.z());
        if (sdf < -truncation) continue;
        TsdfVoxel& out = voxels[(static_cast<size_t>(k) * n + j) * n + i];
        const float tsdf = std::min(1.0f, sdf / truncation);
        if (frame_.rgb != nullptr) Fuse<true>(out, tsdf, frame_.rgb->rgb.data() + 3 * at, pixel_weight_[at], options_.max_weight);
        else Fuse<false>(out, tsdf, nullptr, pixel_weight_[at], options_.max_weight);
        changed = true;
      }
    }
  }
  return changed;
}

}  // namespace a3d::fusion::internal

#include "core/fusion/tsdf_integrator.h"

// The allocation half of TsdfIntegrator: the depth tiles and the blocks in the truncation
// band of the depth points, and the KeySet they are collected in.

#include <algorithm>
#include <cmath>
#include <limits>
#include <thread>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "core/fusion/block_store.h"

namespace a3d::fusion::internal {
namespace {

// floor for |v| < 2^31, without a libm call.
inline int FastFloor(float v) {
  const int i = static_cast<int>(v);
  return i - (v < static_cast<float>(i));
}

uint64_t MixKey(uint64_t x) {  // splitmix64 finalizer
  x ^= x >> 30;
  x *= 0xbf58476d1ce4e5b9ull;
  x ^= x >> 27;
  x *= 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// The band sampling of a frame, in block units (see CollectBandRows).
struct BandSampling {
  float truncation = 0;
  int samples = 0;
  float step = 0;
  Eigen::Matrix3f rotation;  // world_from_camera / block size
  Eigen::Vector3f centre;    // camera centre / block size
};

// Per sample: the lower corner of the block (block units) of the previous pixel's sample;
// NaN for none.
struct BandRowState {
  explicit BandRowState(int samples) : previous(samples) {}
  void Reset() {
    const float nan = std::numeric_limits<float>::quiet_NaN();
    std::fill(previous.begin(), previous.end(), Eigen::Vector3f(nan, nan, nan));
  }
  std::vector<Eigen::Vector3f> previous;
};

// Inserts the block of sample point p (block units) unless it is the previous pixel's.
inline void InsertSampleBlock(const Eigen::Vector3f& p, Eigen::Vector3f& previous, KeySet& blocks) {
  const Eigen::Vector3f offset = p - previous;
  if (offset.x() >= 0 && offset.x() < 1 && offset.y() >= 0 && offset.y() < 1 && offset.z() >= 0 && offset.z() < 1) {
    return;
  }
  const float limit = static_cast<float>(kMaxBlockCoordinate);
  // Also rejects NaN; inside the limit the floors are in range.
  if (!(std::abs(p.x()) < limit && std::abs(p.y()) < limit && std::abs(p.z()) < limit)) return;
  const int bx = FastFloor(p.x()), by = FastFloor(p.y()), bz = FastFloor(p.z());
  previous = Eigen::Vector3f(static_cast<float>(bx), static_cast<float>(by), static_cast<float>(bz));
  blocks.Insert(PackBlockKey(bx, by, bz));
}

// One pixel: its samples along the ray `direction` (block units per metre of z).
inline void CollectPixelBand(const BandSampling& band, float d, const Eigen::Vector3f& direction,
                             BandRowState& state, KeySet& blocks) {
  for (int s = 0; s < band.samples; ++s) {
    const float z = d - band.truncation + s * band.step;
    if (z >= kMinZ) InsertSampleBlock(band.centre + z * direction, state.previous[s], blocks);
  }
}

// Pinhole row: the ray of pixel x is row_ray + x * ray_step. SSE2 takes four pixels at a
// time, one sample after the other: when the sample of all four stays in the previous
// pixel's block (the common case) there is nothing to insert; otherwise the four blocks are
// computed together and compared with the previous one lane by lane, in pixel order.
void CollectBandRowPinhole(const BandSampling& band, const float* depth_row, const Eigen::Vector3f& row_ray,
                           const Eigen::Vector3f& ray_step, int width, BandRowState& state, KeySet& blocks) {
  constexpr int kLanes = 4;
  int x = 0;
#if defined(__SSE2__)
  const __m128 lanes = _mm_setr_ps(0, 1, 2, 3);
  const __m128 one = _mm_set1_ps(1.0f), zero = _mm_setzero_ps(), min_z = _mm_set1_ps(static_cast<float>(kMinZ));
  const __m128 limit = _mm_set1_ps(static_cast<float>(kMaxBlockCoordinate));
  const __m128 sign = _mm_set1_ps(-0.0f);
  const __m128i one_i = _mm_set1_epi32(1);
  for (; x + kLanes <= width; x += kLanes) {
    const __m128 d = _mm_loadu_ps(depth_row + x);
    const __m128 valid = _mm_cmpgt_ps(d, zero);
    if (_mm_movemask_ps(valid) == 0) continue;
    const __m128 pixel = _mm_add_ps(_mm_set1_ps(static_cast<float>(x)), lanes);
    __m128 direction[3];
    for (int a = 0; a < 3; ++a) direction[a] = _mm_add_ps(_mm_set1_ps(row_ray[a]), _mm_mul_ps(pixel, _mm_set1_ps(ray_step[a])));
    for (int s = 0; s < band.samples; ++s) {
      const __m128 z = _mm_add_ps(_mm_sub_ps(d, _mm_set1_ps(band.truncation)), _mm_set1_ps(s * band.step));
      __m128 needed = _mm_and_ps(valid, _mm_cmpge_ps(z, min_z));  // valid and in front of the camera
      __m128 inside = needed;
      __m128 p[3];
      Eigen::Vector3f& previous = state.previous[s];
      for (int a = 0; a < 3; ++a) {
        p[a] = _mm_add_ps(_mm_set1_ps(band.centre[a]), _mm_mul_ps(z, direction[a]));
        const __m128 offset = _mm_sub_ps(p[a], _mm_set1_ps(previous[a]));
        inside = _mm_and_ps(inside, _mm_and_ps(_mm_cmpge_ps(offset, zero), _mm_cmplt_ps(offset, one)));
        needed = _mm_and_ps(needed, _mm_cmplt_ps(_mm_andnot_ps(sign, p[a]), limit));  // |p| < limit, not NaN
      }
      const int needed_lanes = _mm_movemask_ps(needed);
      if (_mm_movemask_ps(inside) == needed_lanes) continue;
      alignas(16) int32_t block[3][kLanes];
      for (int a = 0; a < 3; ++a) {
        // floor: truncate, minus one where that rounded up (negative values).
        const __m128 clamped = _mm_and_ps(needed, p[a]);  // 0 in lanes that are not needed
        const __m128i truncated = _mm_cvttps_epi32(clamped);
        const __m128i rounded_up = _mm_castps_si128(_mm_cmplt_ps(clamped, _mm_cvtepi32_ps(truncated)));
        _mm_store_si128(reinterpret_cast<__m128i*>(block[a]), _mm_sub_epi32(truncated, _mm_and_si128(rounded_up, one_i)));
      }
      for (int lane = 0; lane < kLanes; ++lane) {
        if (!(needed_lanes & (1 << lane))) continue;
        const Eigen::Vector3f corner(static_cast<float>(block[0][lane]), static_cast<float>(block[1][lane]),
                                     static_cast<float>(block[2][lane]));
        if (corner == previous) continue;
        previous = corner;
        blocks.Insert(PackBlockKey(block[0][lane], block[1][lane], block[2][lane]));
      }
    }
  }
#endif
  for (; x < width; ++x) {
    const float d = depth_row[x];
    if (d > 0) CollectPixelBand(band, d, row_ray + static_cast<float>(x) * ray_step, state, blocks);
  }
}

// Any camera: the per-pixel rays of the table (z = 1, NaN where none).
void CollectBandRowGeneric(const BandSampling& band, const float* depth_row, const Eigen::Vector3f* rays, int width,
                           BandRowState& state, KeySet& blocks) {
  for (int x = 0; x < width; ++x) {
    const float d = depth_row[x];
    if (d > 0 && !std::isnan(rays[x].x())) CollectPixelBand(band, d, band.rotation * rays[x], state, blocks);
  }
}

}  // namespace

void KeySet::Clear() {
  if (table_.empty()) table_.assign(1024, kEmpty);
  else std::fill(table_.begin(), table_.end(), kEmpty);
  keys_.clear();
}

void KeySet::Grow() {
  table_.assign(std::max<size_t>(1024, 2 * table_.size()), kEmpty);
  const uint64_t mask = table_.size() - 1;
  for (uint64_t key : keys_) {
    uint64_t i = MixKey(key) & mask;
    while (table_[i] != kEmpty) i = (i + 1) & mask;
    table_[i] = key;
  }
}

void KeySet::Insert(uint64_t key) {
  if (2 * (keys_.size() + 1) > table_.size()) Grow();
  const uint64_t mask = table_.size() - 1;
  uint64_t i = MixKey(key) & mask;
  for (; table_[i] != kEmpty; i = (i + 1) & mask) {
    if (table_[i] == key) return;
  }
  table_[i] = key;
  keys_.push_back(key);
}

bool KeySet::Contains(uint64_t key) const {
  if (table_.empty()) return false;
  const uint64_t mask = table_.size() - 1;
  for (uint64_t i = MixKey(key) & mask; table_[i] != kEmpty; i = (i + 1) & mask) {
    if (table_[i] == key) return true;
  }
  return false;
}

// Splits the image into `threads` bands of whole tile rows; each thread fills its tiles and
// collects its band blocks into its own set; the sets are merged in band order, so the
// result does not depend on the thread count.
void TsdfIntegrator::PrepareTilesAndBand() {
  const features::DepthImage& depth = *frame_.depth;
  tiles_x_ = (depth.width + kDepthTile - 1) / kDepthTile;
  tiles_y_ = (depth.height + kDepthTile - 1) / kDepthTile;
  tile_max_depth_.assign(static_cast<size_t>(tiles_x_) * tiles_y_, 0.0f);
  clean_depth_.resize(depth.depth_m.size());
  pixel_weight_.resize(depth.depth_m.size());
  const int parts = std::max(1, std::min(options_.threads, tiles_y_));
  part_blocks_.resize(parts);
  const auto run = [&](int part) {
    const int row_begin = tiles_y_ * part / parts * kDepthTile;
    const int row_end = std::min(depth.height, tiles_y_ * (part + 1) / parts * kDepthTile);
    FillDepthTiles(row_begin, row_end);
    CollectBandRows(row_begin, row_end, part_blocks_[part]);
  };
  std::vector<std::thread> helpers;
  for (int part = 1; part < parts; ++part) helpers.emplace_back(run, part);
  run(0);
  for (std::thread& helper : helpers) helper.join();
  band_.Clear();
  for (const KeySet& part : part_blocks_) {
    for (uint64_t key : part.keys()) band_.Insert(key);
  }
}

void TsdfIntegrator::FillDepthTiles(int row_begin, int row_end) {
  const features::DepthImage& depth = *frame_.depth;
  const float min_depth = static_cast<float>(options_.min_depth_m);
  const float max_depth = static_cast<float>(options_.max_depth_m);
  const bool noise_weighting = options_.depth_noise_weighting;
  const float noise_a = static_cast<float>(options_.noise_a_m), noise_b = static_cast<float>(options_.noise_b_m);
  for (int y = row_begin; y < row_end; ++y) {
    float* tiles = tile_max_depth_.data() + static_cast<size_t>(y / kDepthTile) * tiles_x_;
    const float* row = depth.depth_m.data() + static_cast<size_t>(y) * depth.width;
    float* clean = clean_depth_.data() + static_cast<size_t>(y) * depth.width;
    float* weight = pixel_weight_.data() + static_cast<size_t>(y) * depth.width;
    for (int x = 0; x < depth.width; ++x) {
      const float d = row[x];
      const bool valid = d >= min_depth && d <= max_depth;  // false for NaN
      clean[x] = valid ? d : 0.0f;
      weight[x] = !valid ? 0.0f : noise_weighting ? DepthNoiseWeight(d, noise_a, noise_b) : 1.0f;
      if (valid) tiles[x / kDepthTile] = std::max(tiles[x / kDepthTile], d);
    }
  }
}

// Samples every valid pixel's band [d - truncation, d + truncation] (in z) at about half a
// block apart, in block units, and inserts the blocks of the samples. Neighbouring pixels
// mostly hit the same blocks, so a sample is inserted only when its block differs from the
// block of the same sample of the previous pixel (an optimisation only: every sampled block
// is still inserted at least once).
void TsdfIntegrator::CollectBandRows(int row_begin, int row_end, KeySet& blocks) const {
  blocks.Clear();
  const features::DepthImage& depth = *frame_.depth;
  const Camera& camera = *frame_.camera;
  BandSampling band;
  band.truncation = static_cast<float>(options_.truncation_m);
  const double block_size = options_.voxel_size_m * options_.block_voxels;
  band.samples = std::max(2, static_cast<int>(std::ceil(2 * band.truncation / (0.5 * block_size))) + 1);
  band.step = 2 * band.truncation / (band.samples - 1);
  // world_from_camera in block units.
  band.rotation = (frame_.world_from_camera_rotation / block_size).cast<float>();
  band.centre = (frame_.camera_centre_world / block_size).cast<float>();
  const Eigen::Vector3f ray_step = band.rotation.col(0) / static_cast<float>(camera.fx);  // pinhole: per pixel in x
  BandRowState state(band.samples);
  for (int y = row_begin; y < row_end; ++y) {
    state.Reset();
    const float* depth_row = clean_depth_.data() + static_cast<size_t>(y) * depth.width;
    if (!frame_.pinhole) {
      CollectBandRowGeneric(band, depth_row, rays_.data() + static_cast<size_t>(y) * depth.width, depth.width, state, blocks);
      continue;
    }
    const Eigen::Vector3f row_ray = band.rotation * Eigen::Vector3f(static_cast<float>(-camera.cx / camera.fx),
                                                                    static_cast<float>((y - camera.cy) / camera.fy), 1.0f);
    CollectBandRowPinhole(band, depth_row, row_ray, ray_step, depth.width, state, blocks);
  }
}

}  // namespace a3d::fusion::internal

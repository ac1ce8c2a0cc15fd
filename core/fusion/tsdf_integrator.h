#pragma once
// One frame's integration work for a TsdfVolume (internal to core/fusion): which blocks the
// truncation band of the depth points touches (allocation, tsdf_band.cc), which allocated
// blocks the frame can change (visibility), and the projective TSDF update of those blocks'
// voxels (tsdf_integrator.cc).

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "core/camera/camera.h"
#include "core/features/features.h"
#include "core/fusion/tsdf_volume.h"
#include "core/geometry/rigid3.h"

namespace a3d::fusion::internal {

// Pixels per edge of the depth tiles (the maximum depth of each, for the visibility test).
inline constexpr int kDepthTile = 16;
// Metres: a point nearer the camera plane than this counts as behind the camera.
inline constexpr double kMinZ = 1e-4;

// (sigma(0.4 m) / sigma(d))^2 for sigma(d) = noise_a + noise_b (d - 0.4 m)^2: 1 at 0.4 m,
// falling with the square of the noise (TsdfOptions::depth_noise_weighting).
inline float DepthNoiseWeight(float depth_m, float noise_a_m, float noise_b_m) {
  const float from_best_m = depth_m - 0.4f;
  const float ratio = noise_a_m / (noise_a_m + noise_b_m * from_best_m * from_best_m);
  return ratio * ratio;
}

// An open-addressing set of block keys, reused frame after frame (no allocation once warm).
class KeySet {
 public:
  void Clear();
  void Insert(uint64_t key);
  bool Contains(uint64_t key) const;
  const std::vector<uint64_t>& keys() const { return keys_; }  // in insertion order

 private:
  static constexpr uint64_t kEmpty = ~uint64_t{0};  // never a packed key (bit 63 unused)
  void Grow();
  std::vector<uint64_t> table_;
  std::vector<uint64_t> keys_;
};

struct BlockWork {
  BlockIndex index;
  TsdfVoxel* voxels = nullptr;
  bool changed = false;  // set by Update: some voxel of the block was updated
};

class TsdfIntegrator {
 public:
  explicit TsdfIntegrator(const TsdfOptions& options) : options_(options) {}

  // Checks the sizes and prepares the frame: camera_from_world, the per-pixel rays, the
  // tiles of maximum depth, and the keys of the blocks in the truncation band.
  absl::Status Prepare(const features::DepthImage& depth, const RgbImage* rgb, const Camera& camera,
                       const Rigid3d& world_from_camera);
  // Blocks the band of the depth points [d - truncation, d + truncation] touches.
  const KeySet& band_blocks() const { return band_; }
  // Whether any voxel of the block can be updated by this frame: conservative (false only
  // when none can), so skipping the others changes nothing.
  bool MayUpdate(const BlockIndex& index) const;
  // Updates the voxels of the blocks, `threads` threads, each block by one thread only.
  void Update(std::vector<BlockWork>& work, int threads) const;

 private:
  struct Frame {
    const features::DepthImage* depth = nullptr;
    const RgbImage* rgb = nullptr;
    const Camera* camera = nullptr;
    bool pinhole = true;  // no distortion: the fast projection
    Eigen::Matrix3d camera_from_world_rotation;
    Eigen::Vector3d camera_from_world_translation;
    Eigen::Matrix3d world_from_camera_rotation;
    Eigen::Vector3d camera_centre_world;
  };

  void PrepareRays(const Camera& camera);
  void PrepareTilesAndBand();
  void FillDepthTiles(int row_begin, int row_end);
  void CollectBandRows(int row_begin, int row_end, KeySet& blocks) const;
  bool PixelBoxMayUpdate(double min_z, const Eigen::Array2d& min_px, const Eigen::Array2d& max_px) const;
  bool UpdateBlock(const BlockIndex& index, TsdfVoxel* voxels) const;
  template <bool kColor>
  bool UpdateBlockPinhole(const BlockIndex& index, TsdfVoxel* voxels) const;
  bool UpdateBlockGeneric(const BlockIndex& index, TsdfVoxel* voxels) const;

  const TsdfOptions options_;
  Frame frame_;
  // Viewing ray of each pixel scaled to z = 1 (camera frame); NaN where there is none.
  std::vector<Eigen::Vector3f> rays_;
  Camera rays_camera_;
  // The depth image with 0 where the depth is outside [min_depth_m, max_depth_m] or NaN.
  std::vector<float> clean_depth_;
  // The observation weight of each pixel's depth (TsdfOptions::depth_noise_weighting; 1
  // without), 0 where the depth is invalid.
  std::vector<float> pixel_weight_;
  // Maximum valid depth in each kTile x kTile pixel tile; 0 where none is valid.
  std::vector<float> tile_max_depth_;
  int tiles_x_ = 0;
  int tiles_y_ = 0;
  std::vector<KeySet> part_blocks_;  // per thread of PrepareTilesAndBand
  KeySet band_;
};

}  // namespace a3d::fusion::internal

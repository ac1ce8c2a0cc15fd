#include "core/fusion/tsdf_volume.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <system_error>

#include "absl/strings/str_cat.h"
#include "core/fusion/block_store.h"
#include "core/fusion/marching_cubes.h"
#include "core/fusion/tsdf_integrator.h"
#include "core/util/status.h"

namespace a3d::fusion {

using internal::BlockSlot;
using internal::PackBlockKey;
using internal::UnpackBlockKey;

struct TsdfVolume::Impl {
  explicit Impl(const TsdfOptions& options) : options(options), store(options), integrator(options) {}

  // The blocks this frame can change: the band blocks, and the allocated blocks in view.
  std::vector<uint64_t> BlocksOfFrame();
  // Allocates or reads back the frame's blocks, evicting older ones first under a budget.
  absl::StatusOr<std::vector<internal::BlockWork>> MakeResident(const std::vector<uint64_t>& keys);

  const TsdfOptions options;
  internal::BlockStore store;
  internal::TsdfIntegrator integrator;
  int64_t clock = 0;  // one tick per operation; blocks remember the last tick that used them
  int64_t integrated_frames = 0;
  int64_t peak_frame_blocks = 0;
  bool has_color = false;
};

std::vector<uint64_t> TsdfVolume::Impl::BlocksOfFrame() {
  const internal::KeySet& band = integrator.band_blocks();
  std::vector<uint64_t> keys = band.keys();
  store.ForEach([&](uint64_t key, BlockSlot&) {
    if (!band.Contains(key) && integrator.MayUpdate(UnpackBlockKey(key))) keys.push_back(key);
  });
  return keys;
}

absl::StatusOr<std::vector<internal::BlockWork>> TsdfVolume::Impl::MakeResident(
    const std::vector<uint64_t>& keys) {
  int64_t incoming_bytes = 0;
  for (uint64_t key : keys) {
    BlockSlot* slot = store.Find(key);
    if (slot == nullptr || !slot->voxels) incoming_bytes += store.block_bytes();
    if (slot != nullptr) slot->last_used = clock;  // protects it from the eviction below
  }
  A3D_RETURN_IF_ERROR(store.EnforceBudget(clock, incoming_bytes));
  std::vector<internal::BlockWork> work;
  work.reserve(keys.size());
  for (uint64_t key : keys) {
    BlockSlot* slot = store.Find(key);
    if (slot == nullptr) {
      slot = &store.Create(key, clock);
    } else {
      A3D_RETURN_IF_ERROR(store.MakeResident(key, *slot));
    }
    work.push_back({UnpackBlockKey(key), slot->voxels.get(), false});
  }
  return work;
}

TsdfVolume::TsdfVolume(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
TsdfVolume::~TsdfVolume() = default;

absl::StatusOr<std::unique_ptr<TsdfVolume>> TsdfVolume::Create(const TsdfOptions& options) {
  A3D_RETURN_IF_ERROR(options.Validate());
  if (!options.swap_dir.empty()) {
    std::error_code error;
    std::filesystem::create_directories(options.swap_dir, error);
    if (error) {
      return absl::FailedPreconditionError(absl::StrCat(
          "TsdfOptions.swap_dir ", options.swap_dir.string(), ": cannot create: ", error.message()));
    }
  }
  return std::unique_ptr<TsdfVolume>(new TsdfVolume(std::make_unique<Impl>(options)));
}

absl::Status TsdfVolume::Integrate(const features::DepthImage& depth, const RgbImage* rgb,
                                   const Camera& camera, const Rigid3d& world_from_camera) {
  Impl& impl = *impl_;
  A3D_RETURN_IF_ERROR(impl.integrator.Prepare(depth, rgb, camera, world_from_camera));
  ++impl.clock;
  const std::vector<uint64_t> keys = impl.BlocksOfFrame();
  A3D_ASSIGN_OR_RETURN(std::vector<internal::BlockWork> work, impl.MakeResident(keys));
  impl.integrator.Update(work, impl.options.threads);
  for (size_t i = 0; i < keys.size(); ++i) {
    if (work[i].changed) impl.store.Find(keys[i])->file_current = false;
  }
  A3D_RETURN_IF_ERROR(impl.store.EnforceBudget(impl.clock, 0));
  ++impl.integrated_frames;
  impl.peak_frame_blocks = std::max<int64_t>(impl.peak_frame_blocks, keys.size());
  impl.has_color = impl.has_color || rgb != nullptr;
  return absl::OkStatus();
}

namespace {

// Blocks for mesh extraction: resident ones in place, swapped-out ones read into a small
// cache that forgets each block once the walk has passed it.
class StoreBlockSource final : public internal::BlockSource {
 public:
  explicit StoreBlockSource(internal::BlockStore& store) : store_(store) {}

  absl::StatusOr<const TsdfVoxel*> Get(const BlockIndex& index) override {
    const uint64_t key = PackBlockKey(index);
    BlockSlot* slot = store_.Find(key);
    if (slot == nullptr) return nullptr;
    if (slot->voxels) return slot->voxels.get();
    auto cached = cache_.find(index);
    if (cached == cache_.end()) {
      A3D_ASSIGN_OR_RETURN(std::unique_ptr<TsdfVoxel[]> voxels, store_.ReadSwapFile(key));
      cached = cache_.emplace(index, std::move(voxels)).first;
    }
    return cached->second.get();
  }

  void ReleaseUpTo(const BlockIndex& index) override {
    const internal::BlockIndexZyxLess less;
    while (!cache_.empty() && !less(index, cache_.begin()->first)) cache_.erase(cache_.begin());
  }

 private:
  internal::BlockStore& store_;
  std::map<BlockIndex, std::unique_ptr<TsdfVoxel[]>, internal::BlockIndexZyxLess> cache_;
};

}  // namespace

absl::StatusOr<TriangleMesh> TsdfVolume::ExtractMesh(const MeshExtractionOptions& options) {
  if (options.min_component_faces < 0 || !std::isfinite(options.min_weight)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "MeshExtractionOptions: min_component_faces must be >= 0 (got ", options.min_component_faces,
        ") and min_weight finite (got ", options.min_weight, ")"));
  }
  std::vector<BlockIndex> blocks;
  for (uint64_t key : impl_->store.Keys()) blocks.push_back(UnpackBlockKey(key));
  std::sort(blocks.begin(), blocks.end(), internal::BlockIndexZyxLess());
  StoreBlockSource source(impl_->store);
  internal::MarchingCubesParams params;
  params.block_voxels = impl_->options.block_voxels;
  params.voxel_size_m = impl_->options.voxel_size_m;
  params.min_weight = options.min_weight;
  params.colors = impl_->has_color;
  A3D_ASSIGN_OR_RETURN(TriangleMesh mesh, internal::MarchBlocks(blocks, source, params));
  if (options.min_component_faces > 0) return RemoveSmallComponents(mesh, options.min_component_faces);
  return mesh;
}

absl::StatusOr<std::optional<TsdfVoxel>> TsdfVolume::VoxelAt(const Eigen::Vector3i& voxel_index) {
  const int n = impl_->options.block_voxels;
  const BlockIndex block(internal::FloorDiv(voxel_index.x(), n), internal::FloorDiv(voxel_index.y(), n),
                         internal::FloorDiv(voxel_index.z(), n));
  if (!internal::BlockIndexInRange(block)) return std::nullopt;
  const uint64_t key = PackBlockKey(block);
  BlockSlot* slot = impl_->store.Find(key);
  if (slot == nullptr) return std::nullopt;
  if (!slot->voxels) {
    slot->last_used = ++impl_->clock;
    A3D_RETURN_IF_ERROR(impl_->store.MakeResident(key, *slot));
    A3D_RETURN_IF_ERROR(impl_->store.EnforceBudget(impl_->clock, 0));
  }
  const Eigen::Vector3i local = voxel_index - block * n;
  return slot->voxels[(static_cast<size_t>(local.z()) * n + local.y()) * n + local.x()];
}

absl::Status TsdfVolume::SwapOutAll() { return impl_->store.SwapOutAll(); }

TsdfStats TsdfVolume::stats() const {
  TsdfStats stats = impl_->store.Stats();
  stats.integrated_frames = impl_->integrated_frames;
  stats.peak_frame_blocks = impl_->peak_frame_blocks;
  return stats;
}

const TsdfOptions& TsdfVolume::options() const { return impl_->options; }

}  // namespace a3d::fusion

#pragma once
// The sparse voxel blocks of a TsdfVolume (internal to core/fusion): a hash map from block
// index to voxels, and their residency under a memory budget. A block that is swapped out
// lives in one file of the swap folder (block_<x>_<y>_<z>.a3dtsdf: a small header with magic,
// version, block size, index and an FNV-1a checksum, then 11 bytes per voxel) and is read
// back when an operation needs it again.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <unordered_map>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/fusion/tsdf_volume.h"

namespace a3d::fusion::internal {

// Block coordinates must lie in [-kMaxBlockCoordinate, kMaxBlockCoordinate) (21 bits each,
// so a key packs into 64 bits: 84 km at 1 cm voxels and 8^3 blocks).
inline constexpr int kMaxBlockCoordinate = 1 << 20;
inline bool BlockCoordinatesInRange(int x, int y, int z) {
  return x >= -kMaxBlockCoordinate && x < kMaxBlockCoordinate && y >= -kMaxBlockCoordinate &&
         y < kMaxBlockCoordinate && z >= -kMaxBlockCoordinate && z < kMaxBlockCoordinate;
}
inline bool BlockIndexInRange(const BlockIndex& index) {
  return BlockCoordinatesInRange(index.x(), index.y(), index.z());
}
// Coordinates in range; bit 63 stays 0.
inline uint64_t PackBlockKey(int x, int y, int z) {
  return (static_cast<uint64_t>(x + kMaxBlockCoordinate) << 42) |
         (static_cast<uint64_t>(y + kMaxBlockCoordinate) << 21) |
         static_cast<uint64_t>(z + kMaxBlockCoordinate);
}
inline uint64_t PackBlockKey(const BlockIndex& index) { return PackBlockKey(index.x(), index.y(), index.z()); }
BlockIndex UnpackBlockKey(uint64_t key);
// Division rounding towards minus infinity (voxel index -> block index).
inline int FloorDiv(int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

// (z, y, x) lexicographic order: the order mesh extraction walks the blocks in.
struct BlockIndexZyxLess {
  bool operator()(const BlockIndex& a, const BlockIndex& b) const {
    if (a.z() != b.z()) return a.z() < b.z();
    if (a.y() != b.y()) return a.y() < b.y();
    return a.x() < b.x();
  }
};

struct BlockSlot {
  std::unique_ptr<TsdfVoxel[]> voxels;  // null while swapped out
  int64_t last_used = 0;                // clock of the last operation that needed the block
  bool file_current = false;            // the swap file holds exactly `voxels`
  bool has_file = false;                // this store wrote a swap file for the block
};

class BlockStore {
 public:
  explicit BlockStore(const TsdfOptions& options);
  ~BlockStore();  // removes the swap files it wrote (best effort)
  BlockStore(const BlockStore&) = delete;
  BlockStore& operator=(const BlockStore&) = delete;

  int voxels_per_block() const { return voxels_per_block_; }
  int64_t block_bytes() const { return block_bytes_; }

  BlockSlot* Find(uint64_t key);
  // A new resident block of unobserved voxels; `key` must not exist yet.
  BlockSlot& Create(uint64_t key, int64_t clock);
  // Reads a swapped-out block back (DataLoss naming the file when it is damaged).
  absl::Status MakeResident(uint64_t key, BlockSlot& slot);
  // Writes the block unless its file is current, then drops the voxels.
  absl::Status Evict(uint64_t key, BlockSlot& slot);
  // With a budget: evicts resident blocks not used by the operation at `clock`, least
  // recently used first, until resident bytes + incoming_bytes fit the budget (or no
  // such block is left: the current operation's blocks always stay).
  absl::Status EnforceBudget(int64_t clock, int64_t incoming_bytes);
  absl::Status SwapOutAll();
  // The voxels of a swapped-out block, read without making it resident.
  absl::StatusOr<std::unique_ptr<TsdfVoxel[]>> ReadSwapFile(uint64_t key);

  std::vector<uint64_t> Keys() const;
  template <typename Function>  // Function(uint64_t key, BlockSlot& slot)
  void ForEach(Function&& function) {
    for (auto& [key, slot] : slots_) function(key, slot);
  }
  // Every field but integrated_frames.
  TsdfStats Stats() const;

 private:
  std::filesystem::path SwapPath(uint64_t key) const;
  absl::Status WriteSwapFile(uint64_t key, const TsdfVoxel* voxels);
  void NoteResident(int64_t delta_blocks);

  const TsdfOptions options_;
  const int voxels_per_block_;
  const int64_t block_bytes_;
  std::unordered_map<uint64_t, BlockSlot> slots_;
  int64_t resident_blocks_ = 0;
  int64_t blocks_written_ = 0;
  int64_t blocks_read_ = 0;
  int64_t peak_resident_bytes_ = 0;
};

}  // namespace a3d::fusion::internal

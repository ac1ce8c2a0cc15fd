#include "core/fusion/block_store.h"

#include <algorithm>
#include <cstring>
#include <system_error>
#include <tuple>

#include "absl/strings/str_cat.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d::fusion::internal {
namespace {

constexpr char kMagic[8] = {'A', '3', 'D', 'T', 'S', 'D', 'F', 'B'};
constexpr uint32_t kVersion = 1;
// magic, version, block_voxels, index (3 x int32), checksum (uint64).
constexpr size_t kHeaderBytes = 8 + 4 + 4 + 12 + 8;
constexpr size_t kVoxelFileBytes = 4 + 4 + 3;  // tsdf, weight, rgb: no padding on disk

uint64_t Fnv1a(const char* data, size_t size) {
  uint64_t hash = 1469598103934665603ull;
  for (size_t i = 0; i < size; ++i) {
    hash ^= static_cast<uint8_t>(data[i]);
    hash *= 1099511628211ull;
  }
  return hash;
}

template <typename T>
void Put(std::string& out, size_t& offset, const T& value) {
  std::memcpy(out.data() + offset, &value, sizeof(T));
  offset += sizeof(T);
}

template <typename T>
T Get(const std::string& in, size_t& offset) {
  T value;
  std::memcpy(&value, in.data() + offset, sizeof(T));
  offset += sizeof(T);
  return value;
}

absl::Status SwapFileError(const std::filesystem::path& path, std::string_view what) {
  return absl::DataLossError(absl::StrCat(path.string(), ": TSDF swap file ", ToAbsl(what)));
}

}  // namespace

BlockIndex UnpackBlockKey(uint64_t key) {
  const auto field = [&](int shift) {
    return static_cast<int>((key >> shift) & ((1u << 21) - 1)) - kMaxBlockCoordinate;
  };
  return BlockIndex(field(42), field(21), field(0));
}

BlockStore::BlockStore(const TsdfOptions& options)
    : options_(options),
      voxels_per_block_(options.block_voxels * options.block_voxels * options.block_voxels),
      block_bytes_(static_cast<int64_t>(voxels_per_block_) * sizeof(TsdfVoxel)) {}

BlockStore::~BlockStore() {
  for (const auto& [key, slot] : slots_) {
    std::error_code ignored;
    if (slot.has_file) std::filesystem::remove(SwapPath(key), ignored);
  }
}

BlockSlot* BlockStore::Find(uint64_t key) {
  auto it = slots_.find(key);
  return it == slots_.end() ? nullptr : &it->second;
}

BlockSlot& BlockStore::Create(uint64_t key, int64_t clock) {
  BlockSlot& slot = slots_[key];
  slot.voxels = std::make_unique<TsdfVoxel[]>(voxels_per_block_);
  slot.last_used = clock;
  NoteResident(+1);
  return slot;
}

void BlockStore::NoteResident(int64_t delta_blocks) {
  resident_blocks_ += delta_blocks;
  peak_resident_bytes_ = std::max(peak_resident_bytes_, resident_blocks_ * block_bytes_);
}

std::filesystem::path BlockStore::SwapPath(uint64_t key) const {
  const BlockIndex index = UnpackBlockKey(key);
  return options_.swap_dir /
         absl::StrCat("block_", index.x(), "_", index.y(), "_", index.z(), ".a3dtsdf");
}

absl::Status BlockStore::WriteSwapFile(uint64_t key, const TsdfVoxel* voxels) {
  std::string content(kHeaderBytes + kVoxelFileBytes * voxels_per_block_, '\0');
  size_t offset = kHeaderBytes;
  for (int i = 0; i < voxels_per_block_; ++i) {
    Put(content, offset, voxels[i].tsdf);
    Put(content, offset, voxels[i].weight);
    Put(content, offset, voxels[i].rgb);
  }
  const BlockIndex index = UnpackBlockKey(key);
  offset = 0;
  std::memcpy(content.data(), kMagic, sizeof(kMagic));
  offset += sizeof(kMagic);
  Put(content, offset, kVersion);
  Put(content, offset, static_cast<uint32_t>(options_.block_voxels));
  for (int axis = 0; axis < 3; ++axis) Put(content, offset, static_cast<int32_t>(index[axis]));
  Put(content, offset, Fnv1a(content.data() + kHeaderBytes, content.size() - kHeaderBytes));
  A3D_RETURN_IF_ERROR(WriteFileAtomically(SwapPath(key), content));
  ++blocks_written_;
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<TsdfVoxel[]>> BlockStore::ReadSwapFile(uint64_t key) {
  const std::filesystem::path path = SwapPath(key);
  absl::StatusOr<std::string> content = ReadFileToString(path);
  if (!content.ok()) return SwapFileError(path, absl::StrCat("unreadable: ", content.status().message()));
  const size_t expected = kHeaderBytes + kVoxelFileBytes * voxels_per_block_;
  if (content->size() != expected) {
    return SwapFileError(path, absl::StrCat("has ", content->size(), " bytes, expected ", expected));
  }
  if (std::memcmp(content->data(), kMagic, sizeof(kMagic)) != 0) return SwapFileError(path, "has a bad magic");
  size_t offset = sizeof(kMagic);
  const uint32_t version = Get<uint32_t>(*content, offset);
  if (version != kVersion) return SwapFileError(path, absl::StrCat("has version ", version, ", expected ", kVersion));
  const uint32_t block_voxels = Get<uint32_t>(*content, offset);
  BlockIndex index;
  for (int axis = 0; axis < 3; ++axis) index[axis] = Get<int32_t>(*content, offset);
  if (block_voxels != static_cast<uint32_t>(options_.block_voxels) || index != UnpackBlockKey(key)) {
    return SwapFileError(path, "holds another block");
  }
  const uint64_t checksum = Get<uint64_t>(*content, offset);
  if (checksum != Fnv1a(content->data() + kHeaderBytes, content->size() - kHeaderBytes)) {
    return SwapFileError(path, "fails its checksum");
  }
  auto voxels = std::make_unique<TsdfVoxel[]>(voxels_per_block_);
  for (int i = 0; i < voxels_per_block_; ++i) {
    voxels[i].tsdf = Get<float>(*content, offset);
    voxels[i].weight = Get<float>(*content, offset);
    voxels[i].rgb = Get<std::array<uint8_t, 3>>(*content, offset);
  }
  ++blocks_read_;
  return voxels;
}

absl::Status BlockStore::MakeResident(uint64_t key, BlockSlot& slot) {
  if (slot.voxels) return absl::OkStatus();
  A3D_ASSIGN_OR_RETURN(slot.voxels, ReadSwapFile(key));
  slot.file_current = true;
  NoteResident(+1);
  return absl::OkStatus();
}

absl::Status BlockStore::Evict(uint64_t key, BlockSlot& slot) {
  if (!slot.voxels) return absl::OkStatus();
  if (!slot.file_current) {
    A3D_RETURN_IF_ERROR(WriteSwapFile(key, slot.voxels.get()));
    slot.file_current = true;
    slot.has_file = true;
  }
  slot.voxels.reset();
  NoteResident(-1);
  return absl::OkStatus();
}

absl::Status BlockStore::EnforceBudget(int64_t clock, int64_t incoming_bytes) {
  const int64_t budget = options_.memory_budget_bytes;
  if (budget <= 0 || resident_blocks_ * block_bytes_ + incoming_bytes <= budget) {
    return absl::OkStatus();
  }
  // (last_used, key): oldest first; the key makes the order independent of the hash map.
  std::vector<std::pair<int64_t, uint64_t>> candidates;
  for (const auto& [key, slot] : slots_) {
    if (slot.voxels && slot.last_used < clock) candidates.emplace_back(slot.last_used, key);
  }
  std::sort(candidates.begin(), candidates.end());
  for (const auto& [last_used, key] : candidates) {
    if (resident_blocks_ * block_bytes_ + incoming_bytes <= budget) break;
    A3D_RETURN_IF_ERROR(Evict(key, slots_.at(key)));
  }
  return absl::OkStatus();
}

absl::Status BlockStore::SwapOutAll() {
  if (options_.swap_dir.empty()) {
    return absl::FailedPreconditionError("SwapOutAll needs TsdfOptions.swap_dir");
  }
  for (uint64_t key : Keys()) A3D_RETURN_IF_ERROR(Evict(key, slots_.at(key)));
  return absl::OkStatus();
}

std::vector<uint64_t> BlockStore::Keys() const {
  std::vector<uint64_t> keys;
  keys.reserve(slots_.size());
  for (const auto& [key, slot] : slots_) keys.push_back(key);
  std::sort(keys.begin(), keys.end());
  return keys;
}

TsdfStats BlockStore::Stats() const {
  TsdfStats stats;
  stats.blocks = static_cast<int64_t>(slots_.size());
  stats.resident_blocks = resident_blocks_;
  stats.swapped_out_blocks = stats.blocks - resident_blocks_;
  stats.blocks_written = blocks_written_;
  stats.blocks_read = blocks_read_;
  stats.resident_bytes = resident_blocks_ * block_bytes_;
  stats.peak_resident_bytes = peak_resident_bytes_;
  return stats;
}

}  // namespace a3d::fusion::internal

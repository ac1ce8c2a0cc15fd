#include "core/fusion/free_space.h"

#include <cmath>
#include <limits>
#include <string>

#include "absl/strings/str_cat.h"
#include "core/util/byte_buffer.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d::fusion {
namespace {

constexpr char kMagic[8] = {'A', '3', 'D', 'F', 'R', 'E', 'E', '1'};
constexpr uint32_t kVersion = 1;

// Block coordinates packed 21 bits each (offset so negative ones fit): +-1M blocks per axis.
constexpr int64_t kKeyOffset = int64_t{1} << 20;
uint64_t BlockKey(const Eigen::Vector3i& block) {
  return (static_cast<uint64_t>(block.x() + kKeyOffset) << 42) | (static_cast<uint64_t>(block.y() + kKeyOffset) << 21) |
         static_cast<uint64_t>(block.z() + kKeyOffset);
}

int FloorDiv(int value, int divisor) { return value >= 0 ? value / divisor : -((-value + divisor - 1) / divisor); }

Eigen::Vector3i BlockOf(const Eigen::Vector3i& cell) {
  constexpr int n = FreeSpaceGrid::kBlockCells;
  return {FloorDiv(cell.x(), n), FloorDiv(cell.y(), n), FloorDiv(cell.z(), n)};
}

int BitIndex(const Eigen::Vector3i& cell, const Eigen::Vector3i& block) {
  constexpr int n = FreeSpaceGrid::kBlockCells;
  const Eigen::Vector3i local = cell - block * n;
  return (local.z() * n + local.y()) * n + local.x();
}

// Amanatides & Woo (1987): the cells a segment from `from` to `to` (in cell units) passes
// through, in order, each with the segment parameter in [0, 1] where the segment enters it.
template <typename Visit>
void TraverseCells(const Eigen::Vector3d& from, const Eigen::Vector3d& to, Visit&& visit) {
  Eigen::Vector3i cell(static_cast<int>(std::floor(from.x())), static_cast<int>(std::floor(from.y())),
                       static_cast<int>(std::floor(from.z())));
  const Eigen::Vector3i last(static_cast<int>(std::floor(to.x())), static_cast<int>(std::floor(to.y())),
                             static_cast<int>(std::floor(to.z())));
  const Eigen::Vector3d delta = to - from;
  Eigen::Vector3i step;
  Eigen::Vector3d t_max, t_delta;
  constexpr double kInfinity = std::numeric_limits<double>::infinity();
  for (int axis = 0; axis < 3; ++axis) {
    if (delta[axis] > 0) {
      step[axis] = 1;
      t_delta[axis] = 1.0 / delta[axis];
      t_max[axis] = (cell[axis] + 1 - from[axis]) * t_delta[axis];
    } else if (delta[axis] < 0) {
      step[axis] = -1;
      t_delta[axis] = -1.0 / delta[axis];
      t_max[axis] = (from[axis] - cell[axis]) * t_delta[axis];
    } else {
      step[axis] = 0;
      t_delta[axis] = kInfinity;
      t_max[axis] = kInfinity;
    }
  }
  double t_enter = 0;
  // The cells visited are bounded by the Manhattan distance between the end cells.
  const int limit = (last - cell).cwiseAbs().sum() + 1;
  for (int visited = 0; visited < limit; ++visited) {
    if (!visit(cell, t_enter)) return;
    int axis = 0;
    if (t_max[1] < t_max[axis]) axis = 1;
    if (t_max[2] < t_max[axis]) axis = 2;
    if (t_max[axis] > 1) return;
    t_enter = t_max[axis];
    cell[axis] += step[axis];
    t_max[axis] += t_delta[axis];
  }
}

}  // namespace

absl::Status FreeSpaceOptions::Validate() const {
  if (!(cell_size_m > 0) || !std::isfinite(cell_size_m)) {
    return absl::InvalidArgumentError(absl::StrCat("FreeSpaceOptions.cell_size_m must be positive, got ", cell_size_m));
  }
  if (!(surface_margin_m >= 0) || !std::isfinite(surface_margin_m)) {
    return absl::InvalidArgumentError(
        absl::StrCat("FreeSpaceOptions.surface_margin_m must be non-negative, got ", surface_margin_m));
  }
  if (pixel_stride < 1) {
    return absl::InvalidArgumentError(absl::StrCat("FreeSpaceOptions.pixel_stride must be at least 1, got ", pixel_stride));
  }
  if (!(max_depth_m > min_depth_m) || !(min_depth_m >= 0)) {
    return absl::InvalidArgumentError(absl::StrCat("FreeSpaceOptions: depth range [", min_depth_m, ", ", max_depth_m,
                                                   "] m is empty or negative"));
  }
  return absl::OkStatus();
}

FreeSpaceGrid::FreeSpaceGrid(const FreeSpaceOptions& options) : options_(options) {}

Eigen::Vector3i FreeSpaceGrid::CellOf(const Eigen::Vector3d& point_world) const {
  const Eigen::Vector3d scaled = point_world / options_.cell_size_m;
  return {static_cast<int>(std::floor(scaled.x())), static_cast<int>(std::floor(scaled.y())),
          static_cast<int>(std::floor(scaled.z()))};
}

bool FreeSpaceGrid::IsFree(const Eigen::Vector3i& cell) const {
  const Eigen::Vector3i block = BlockOf(cell);
  const auto it = blocks_.find(BlockKey(block));
  if (it == blocks_.end()) return false;
  const int bit = BitIndex(cell, block);
  return (it->second[bit / 64] >> (bit % 64)) & 1;
}

bool FreeSpaceGrid::IsFreeAt(const Eigen::Vector3d& point_world) const { return IsFree(CellOf(point_world)); }

int64_t FreeSpaceGrid::free_cells() const {
  int64_t count = 0;
  for (const auto& [key, block] : blocks_) {
    for (uint64_t word : block) count += __builtin_popcountll(word);
  }
  return count;
}

void FreeSpaceGrid::MarkCell(const Eigen::Vector3i& cell, LastBlock& last) {
  const Eigen::Vector3i block = BlockOf(cell);
  const uint64_t key = BlockKey(block);
  if (key != last.key) {
    auto [it, inserted] = blocks_.try_emplace(key);
    if (inserted) it->second.fill(0);
    last = {key, &it->second};
  }
  const int bit = BitIndex(cell, block);
  (*last.block)[bit / 64] |= uint64_t{1} << (bit % 64);
}

void FreeSpaceGrid::MarkSegment(const Eigen::Vector3d& from_world, const Eigen::Vector3d& to_world, LastBlock& last) {
  TraverseCells(from_world / options_.cell_size_m, to_world / options_.cell_size_m,
                [&](const Eigen::Vector3i& cell, double) {
                  MarkCell(cell, last);
                  return true;
                });
}

absl::Status FreeSpaceGrid::Carve(const features::DepthImage& depth, const Camera& camera,
                                  const Rigid3d& world_from_camera) {
  A3D_RETURN_IF_ERROR(options_.Validate());
  if (depth.width != camera.width || depth.height != camera.height ||
      depth.depth_m.size() != static_cast<size_t>(depth.width) * depth.height) {
    return absl::InvalidArgumentError(absl::StrCat("free space: the depth image is ", depth.width, "x", depth.height,
                                                   ", the camera ", camera.width, "x", camera.height));
  }
  const Eigen::Vector3d centre_world = world_from_camera.translation;
  LastBlock last;
  for (int y = options_.pixel_stride / 2; y < depth.height; y += options_.pixel_stride) {
    for (int x = options_.pixel_stride / 2; x < depth.width; x += options_.pixel_stride) {
      const float d = depth.at(x, y);
      if (!std::isfinite(d) || d < options_.min_depth_m || d > options_.max_depth_m) continue;
      const std::optional<Eigen::Vector3d> p_camera = camera.Unproject(Eigen::Vector2d(x, y), d);
      if (!p_camera) continue;
      const double length_m = p_camera->norm();
      if (length_m <= options_.surface_margin_m) continue;
      const Eigen::Vector3d end_camera = *p_camera * (1.0 - options_.surface_margin_m / length_m);
      MarkSegment(centre_world, world_from_camera * end_camera, last);
    }
  }
  return absl::OkStatus();
}

std::optional<double> FreeSpaceGrid::ThroughUnobserved(const Eigen::Vector3d& origin_world,
                                                       const Eigen::Vector3d& direction_world, double hit_m,
                                                       const Eigen::Vector3d& hit_normal_world,
                                                       const UnobservedCheckOptions& options,
                                                       const std::function<bool(double)>& entry_at_a_surface) const {
  if (!(hit_m > 0) || blocks_.empty()) return std::nullopt;
  const auto may_be_a_hole = [&](double start_m) { return !entry_at_a_surface || entry_at_a_surface(start_m); };
  const double cell = options_.cell_size_m;
  const Eigen::Vector3d from = origin_world / cell, to = (origin_world + hit_m * direction_world) / cell;
  bool been_free = false;
  double run_start_m = -1;  // where the current run of unobserved cells began; -1: in free space
  std::optional<double> hole_m;
  TraverseCells(from, to, [&](const Eigen::Vector3i& visited, double t_enter) {
    const double t_m = t_enter * hit_m;
    if (!IsFree(visited)) {
      if (run_start_m < 0) run_start_m = t_m;
      return true;
    }
    // Back in free space: the run just left was a hole if it was long enough.
    if (been_free && run_start_m >= 0 && t_m - run_start_m > options.min_hole_m && may_be_a_hole(run_start_m)) {
      hole_m = run_start_m;
      return false;
    }
    been_free = true;
    run_start_m = -1;
    return true;
  });
  if (hole_m) return hole_m;
  if (!been_free || run_start_m < 0) return std::nullopt;
  const double run_m = hit_m - run_start_m;
  if (run_m <= options.min_hole_m) return std::nullopt;
  // The run that ends at the hit: the surface's skin unless it is deeper than that.
  const double normal_norm = hit_normal_world.norm();
  const double cos_incidence = normal_norm > 0 ? std::abs(direction_world.dot(hit_normal_world)) / normal_norm : 1.0;
  if (run_m * cos_incidence <= options.skin_m || !may_be_a_hole(run_start_m)) return std::nullopt;
  return run_start_m;
}

absl::Status FreeSpaceGrid::Write(const std::filesystem::path& path) const {
  ByteWriter writer;
  writer.Text(std::string_view(kMagic, sizeof(kMagic)));
  writer.U32(kVersion);
  writer.F64(options_.cell_size_m);
  writer.F64(options_.surface_margin_m);
  writer.U64(blocks_.size());
  for (const auto& [key, block] : blocks_) {
    writer.U64(key);
    for (uint64_t word : block) writer.U64(word);
  }
  return WriteFileAtomically(path, writer.Take());
}

absl::StatusOr<FreeSpaceGrid> FreeSpaceGrid::Read(const std::filesystem::path& path) {
  A3D_ASSIGN_OR_RETURN(const std::string bytes, ReadFileToString(path));
  const auto bad = [&](const std::string& what) {
    return absl::InvalidArgumentError(absl::StrCat(path.string(), ": not a free-space grid (", what, ")"));
  };
  ByteReader reader(bytes);
  if (reader.Text(sizeof(kMagic)) != std::string_view(kMagic, sizeof(kMagic))) return bad("wrong magic");
  const uint32_t version = reader.U32();
  FreeSpaceOptions options;
  options.cell_size_m = reader.F64();
  options.surface_margin_m = reader.F64();
  const uint64_t count = reader.U64();
  if (reader.failed()) return bad("header cut short");
  if (version != kVersion) return bad(absl::StrCat("version ", version, ", this build reads ", kVersion));
  if (!options.Validate().ok()) return bad(absl::StrCat("cell size ", options.cell_size_m, " m"));
  constexpr size_t kRecordBytes = sizeof(uint64_t) + sizeof(Block);
  if (reader.remaining() != count * kRecordBytes) {
    return bad(absl::StrCat(count, " blocks announced, ", reader.remaining(), " bytes of ", count * kRecordBytes,
                            " there"));
  }
  FreeSpaceGrid grid(options);
  grid.blocks_.reserve(count);
  for (uint64_t i = 0; i < count; ++i) {
    Block& block = grid.blocks_[reader.U64()];
    for (uint64_t& word : block) word = reader.U64();
  }
  return grid;
}

}  // namespace a3d::fusion

// TsdfOptions::Validate (declared in tsdf_volume.h).

#include <cmath>

#include "absl/strings/str_cat.h"
#include "core/fusion/tsdf_volume.h"
#include "core/util/status.h"

namespace a3d::fusion {
namespace {

absl::Status Bad(std::string_view option, std::string_view requirement, double value) {
  return absl::InvalidArgumentError(absl::StrCat("TsdfOptions.", ToAbsl(option), " must be ",
                                                 ToAbsl(requirement), ", got ", value));
}

}  // namespace

absl::Status TsdfOptions::Validate() const {
  if (!(voxel_size_m > 0) || !std::isfinite(voxel_size_m)) return Bad("voxel_size_m", "positive and finite", voxel_size_m);
  if (!(truncation_m >= 2 * voxel_size_m) || !std::isfinite(truncation_m)) {
    return Bad("truncation_m", absl::StrCat("finite and at least 2 voxels (", 2 * voxel_size_m, " m)"), truncation_m);
  }
  if (block_voxels < 4 || block_voxels > 32) return Bad("block_voxels", "in [4, 32]", block_voxels);
  if (!(min_depth_m >= 0) || !std::isfinite(min_depth_m)) return Bad("min_depth_m", "non-negative and finite", min_depth_m);
  if (!(max_depth_m > min_depth_m) || !std::isfinite(max_depth_m)) {
    return Bad("max_depth_m", absl::StrCat("finite and above min_depth_m (", min_depth_m, ")"), max_depth_m);
  }
  if (!(max_weight > 0) || !std::isfinite(max_weight)) return Bad("max_weight", "positive and finite", max_weight);
  if (depth_noise_weighting) {
    if (!(noise_a_m > 0) || !std::isfinite(noise_a_m)) return Bad("noise_a_m", "positive and finite", noise_a_m);
    if (!(noise_b_m >= 0) || !std::isfinite(noise_b_m)) return Bad("noise_b_m", "non-negative and finite", noise_b_m);
  }
  if (threads < 1) return Bad("threads", "at least 1", threads);
  if (memory_budget_bytes < 0) return Bad("memory_budget_bytes", "non-negative (0: unlimited)", static_cast<double>(memory_budget_bytes));
  if (memory_budget_bytes > 0 && swap_dir.empty()) {
    return absl::InvalidArgumentError("TsdfOptions.swap_dir must be set when memory_budget_bytes > 0");
  }
  return absl::OkStatus();
}

}  // namespace a3d::fusion

#pragma once
// Procedural shop floor: room, aisles of shelves, product packages textured with product
// photos, point lights. Deterministic for a seed.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/sim/scene.h"

namespace a3d::sim {

struct ShopOptions {
  double room_length_m = 8.0;     // along x
  double room_width_m = 4.0;      // along y
  double ceiling_height_m = 3.0;
  int aisles = 1;                 // each aisle has a shelf row on both sides
  double aisle_width_m = 1.6;
  double shelf_length_m = 6.0;
  double shelf_depth_m = 0.45;
  double shelf_height_m = 1.8;
  int shelf_levels = 4;
  double package_fill = 0.85;     // fraction of shelf length filled with packages
  // Product photos. Empty: Debian's opencv-doc images, else procedurally drawn labels.
  std::filesystem::path texture_dir;
  // Packages of one brand that look nearly alike placed side by side (the paper's false
  // positives came from such look-alikes): how many such groups per shelf row.
  int lookalike_groups = 2;
  uint32_t seed = 1;

  absl::Status Validate() const;
};

absl::StatusOr<SimScene> BuildShopScene(const ShopOptions& options);

// Product photos from `dir` (jpg/png), else the opencv-doc images, else generated labels;
// at least `min_count` images, with their names. Exposed for tests and previews.
absl::StatusOr<std::vector<std::pair<std::string, cv::Mat>>> LoadProductTextures(
    const std::filesystem::path& dir, int min_count, uint32_t seed);

}  // namespace a3d::sim

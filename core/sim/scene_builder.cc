#include "core/sim/scene_builder.h"

#include <algorithm>
#include <random>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "core/util/logging.h"
#include "core/util/status.h"

namespace a3d::sim {
namespace fs = std::filesystem;

namespace {

constexpr char kOpenCvDocImages[] = "/usr/share/doc/opencv-doc/examples/data";

// ------------------------------------------------------------------ textures
std::vector<fs::path> ImageFiles(const fs::path& dir) {
  std::vector<fs::path> files;
  std::error_code error;
  if (dir.empty() || !fs::is_directory(dir, error)) return files;
  for (const auto& entry : fs::directory_iterator(dir, error)) {
    const std::string ext = entry.path().extension().string();
    if (ext == ".jpg" || ext == ".jpeg" || ext == ".png") files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

// A label drawn with OpenCV: coloured background, stripes and text, distinct per index.
cv::Mat DrawLabel(int index, std::mt19937& rng) {
  std::uniform_int_distribution<int> channel(40, 230);
  cv::Mat image(256, 256, CV_8UC3, cv::Scalar(channel(rng), channel(rng), channel(rng)));
  for (int stripe = 0; stripe < 4; ++stripe) {
    const int y = 30 + stripe * 55;
    cv::rectangle(image, {10, y}, {246, y + 18}, cv::Scalar(channel(rng), channel(rng), channel(rng)), cv::FILLED);
  }
  cv::circle(image, {128, 150}, 40 + index % 30, cv::Scalar(channel(rng), channel(rng), channel(rng)), cv::FILLED);
  cv::putText(image, fmt::format("P{:02d}", index), {60, 140}, cv::FONT_HERSHEY_DUPLEX, 2.0, cv::Scalar(20, 20, 20), 3);
  return image;
}

// A look-alike of `image`: same design, slightly shifted hue and a changed corner badge.
cv::Mat MakeLookalike(const cv::Mat& image, int variant) {
  cv::Mat hsv;
  cv::cvtColor(image, hsv, cv::COLOR_BGR2HSV);
  std::vector<cv::Mat> channels;
  cv::split(hsv, channels);
  channels[0] += cv::Scalar(6 * variant);
  cv::merge(channels, hsv);
  cv::Mat out;
  cv::cvtColor(hsv, out, cv::COLOR_HSV2BGR);
  const int r = std::max(6, out.cols / 10);
  cv::circle(out, {out.cols - r - 4, r + 4}, r, cv::Scalar(40 * variant % 255, 200, 255 - 50 * variant % 255), cv::FILLED);
  return out;
}

}  // namespace

absl::StatusOr<std::vector<std::pair<std::string, cv::Mat>>> LoadProductTextures(const fs::path& dir, int min_count,
                                                                                 uint32_t seed) {
  std::vector<std::pair<std::string, cv::Mat>> textures;
  std::vector<fs::path> files = ImageFiles(dir);
  if (!dir.empty() && files.empty()) {
    return absl::NotFoundError(absl::StrCat(dir.string(), ": texture folder has no .jpg or .png images"));
  }
  if (files.empty()) files = ImageFiles(kOpenCvDocImages);
  for (const fs::path& file : files) {
    cv::Mat image = cv::imread(file.string(), cv::IMREAD_COLOR);
    if (image.empty()) {
      A3D_LOG_WARN("skipping unreadable texture {}", file.string());
      continue;
    }
    if (image.cols > 512 || image.rows > 512) {
      const double scale = 512.0 / std::max(image.cols, image.rows);
      cv::resize(image, image, {}, scale, scale, cv::INTER_AREA);
    }
    textures.emplace_back(file.stem().string(), image);
  }
  std::mt19937 rng(seed);
  for (int i = static_cast<int>(textures.size()); i < min_count; ++i) {
    textures.emplace_back(fmt::format("label_{:02d}", i), DrawLabel(i, rng));
  }
  return textures;
}

absl::Status ShopOptions::Validate() const {
  auto positive = [](double value, const char* name) -> absl::Status {
    if (!(value > 0)) return absl::InvalidArgumentError(absl::StrCat("shop option '", name, "' must be > 0, got ", value));
    return absl::OkStatus();
  };
  A3D_RETURN_IF_ERROR(positive(room_length_m, "room_length_m"));
  A3D_RETURN_IF_ERROR(positive(room_width_m, "room_width_m"));
  A3D_RETURN_IF_ERROR(positive(ceiling_height_m, "ceiling_height_m"));
  A3D_RETURN_IF_ERROR(positive(aisle_width_m, "aisle_width_m"));
  A3D_RETURN_IF_ERROR(positive(shelf_length_m, "shelf_length_m"));
  A3D_RETURN_IF_ERROR(positive(shelf_depth_m, "shelf_depth_m"));
  A3D_RETURN_IF_ERROR(positive(shelf_height_m, "shelf_height_m"));
  if (aisles < 1) return absl::InvalidArgumentError(absl::StrCat("shop option 'aisles' must be >= 1, got ", aisles));
  if (shelf_levels < 1) return absl::InvalidArgumentError("shop option 'shelf_levels' must be >= 1");
  if (!(package_fill > 0 && package_fill <= 1)) return absl::InvalidArgumentError("shop option 'package_fill' must be in (0, 1]");
  if (lookalike_groups < 0) return absl::InvalidArgumentError("shop option 'lookalike_groups' must be >= 0");
  if (shelf_height_m >= ceiling_height_m) return absl::InvalidArgumentError("shelves must be lower than the ceiling");
  if (shelf_length_m > room_length_m - 1.0) {
    return absl::InvalidArgumentError(absl::StrCat("shelf_length_m ", shelf_length_m, " leaves no walkway in a room of length ",
                                                   room_length_m, " (needs 1 m)"));
  }
  const double row_pitch = aisle_width_m + 2 * shelf_depth_m;
  if (aisles * row_pitch + shelf_depth_m > room_width_m) {
    return absl::InvalidArgumentError(absl::StrCat(aisles, " aisles of ", aisle_width_m, " m need a room width of ",
                                                   aisles * row_pitch + shelf_depth_m, " m, room_width_m is ", room_width_m));
  }
  return absl::OkStatus();
}

}  // namespace a3d::sim

namespace a3d::sim {
namespace {

// Appends geometry to a SimScene's mesh.
class MeshBuilder {
 public:
  explicit MeshBuilder(SimScene* scene) : scene_(scene) {}

  // Quad a-b-c-d counter-clockwise seen from the side it faces; UV (0,0) at a, (1,1) at c.
  void AddQuad(const Eigen::Vector3f& a, const Eigen::Vector3f& b, const Eigen::Vector3f& c, const Eigen::Vector3f& d,
               int material, int roi = -1) {
    SceneMesh& mesh = scene_->mesh;
    const int base = static_cast<int>(mesh.vertices.size());
    for (const Eigen::Vector3f& v : {a, b, c, d}) mesh.vertices.push_back(v);
    // Image rows grow downwards: v = 1 - t so the texture appears upright.
    for (const Eigen::Vector2f& uv : {Eigen::Vector2f(0, 1), Eigen::Vector2f(1, 1), Eigen::Vector2f(1, 0), Eigen::Vector2f(0, 0)}) {
      mesh.uvs.push_back(uv);
    }
    mesh.faces.emplace_back(base, base + 1, base + 2);
    mesh.faces.emplace_back(base, base + 2, base + 3);
    for (int i = 0; i < 2; ++i) {
      mesh.face_material.push_back(material);
      mesh.face_roi.push_back(roi);
    }
  }

  // Axis-aligned box; `front_material` (and `roi`) on the face whose outward normal is
  // `front_normal_y` (+1 or -1) along y, `material` elsewhere.
  void AddBox(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, int material, int front_material = -1,
              float front_normal_y = 0, int roi = -1) {
    const float x0 = lo.x(), y0 = lo.y(), z0 = lo.z(), x1 = hi.x(), y1 = hi.y(), z1 = hi.z();
    const int front_minus = front_normal_y < 0 && front_material >= 0 ? front_material : material;
    const int front_plus = front_normal_y > 0 && front_material >= 0 ? front_material : material;
    const int roi_minus = front_normal_y < 0 ? roi : -1, roi_plus = front_normal_y > 0 ? roi : -1;
    AddQuad({x0, y0, z0}, {x1, y0, z0}, {x1, y0, z1}, {x0, y0, z1}, front_minus, roi_minus);  // -y
    AddQuad({x1, y1, z0}, {x0, y1, z0}, {x0, y1, z1}, {x1, y1, z1}, front_plus, roi_plus);    // +y
    AddQuad({x0, y1, z0}, {x0, y0, z0}, {x0, y0, z1}, {x0, y1, z1}, material);              // -x
    AddQuad({x1, y0, z0}, {x1, y1, z0}, {x1, y1, z1}, {x1, y0, z1}, material);              // +x
    AddQuad({x0, y0, z1}, {x1, y0, z1}, {x1, y1, z1}, {x0, y1, z1}, material);              // +z
    AddQuad({x0, y1, z0}, {x1, y1, z0}, {x1, y0, z0}, {x0, y0, z0}, material);              // -z
  }

  int AddMaterial(const std::string& name, const Eigen::Vector3f& albedo, int texture = -1) {
    scene_->materials.push_back({name, albedo, texture});
    return static_cast<int>(scene_->materials.size()) - 1;
  }

  int AddTexture(const std::string& name, cv::Mat image) {
    scene_->textures.push_back(std::move(image));
    scene_->texture_names.push_back(name);
    return static_cast<int>(scene_->textures.size()) - 1;
  }

 private:
  SimScene* scene_;
};

// Speckled tile texture: gives SLAM and localization something to match on floors and walls.
cv::Mat MakeSpeckleTexture(const cv::Scalar& base, std::mt19937& rng, int size = 512) {
  cv::Mat image(size, size, CV_8UC3, base);
  std::uniform_int_distribution<int> pos(0, size - 1), radius(2, 9), shade(-60, 60);
  for (int i = 0; i < 260; ++i) {
    const int s = shade(rng);
    cv::circle(image, {pos(rng), pos(rng)}, radius(rng), base + cv::Scalar(s, s, s), cv::FILLED);
  }
  cv::rectangle(image, {0, 0}, {size - 1, size - 1}, base * 0.6, 6);  // grout lines
  return image;
}

Eigen::Vector3f MeanAlbedo(const cv::Mat& image) {
  const cv::Scalar mean = cv::mean(image);
  auto linear = [](double srgb) { return static_cast<float>(std::pow(srgb / 255.0, 2.2)); };
  return {linear(mean[2]), linear(mean[1]), linear(mean[0])};
}

struct Product {
  std::string name;
  int material;
  int texture;
};

struct ShelfRow {
  float x0, x1;       // extent along the aisle
  float y_back, y_front;
  float facing;       // +1: front faces +y, -1: faces -y
};

void AddRoomShell(const ShopOptions& o, MeshBuilder& builder, std::mt19937& rng) {
  const float length = static_cast<float>(o.room_length_m), width = static_cast<float>(o.room_width_m);
  const float height = static_cast<float>(o.ceiling_height_m);
  const int floor_tex = builder.AddTexture("floor_tiles", MakeSpeckleTexture({150, 160, 165}, rng));
  const int wall_tex = builder.AddTexture("wall_plaster", MakeSpeckleTexture({190, 200, 215}, rng));
  const int floor = builder.AddMaterial("floor", {0.5f, 0.5f, 0.5f}, floor_tex);
  const int wall = builder.AddMaterial("wall", {0.6f, 0.6f, 0.6f}, wall_tex);
  const int ceiling = builder.AddMaterial("ceiling", {0.8f, 0.8f, 0.8f});
  constexpr float kTile = 1.0f;  // one texture repeat per metre
  for (float x = 0; x < length - 1e-4f; x += kTile) {
    const float x1 = std::min(length, x + kTile);
    for (float y = 0; y < width - 1e-4f; y += kTile) {
      const float y1 = std::min(width, y + kTile);
      builder.AddQuad({x, y, 0}, {x1, y, 0}, {x1, y1, 0}, {x, y1, 0}, floor);
      builder.AddQuad({x, y1, height}, {x1, y1, height}, {x1, y, height}, {x, y, height}, ceiling);
    }
  }
  for (float z = 0; z < height - 1e-4f; z += kTile) {
    const float z1 = std::min(height, z + kTile);
    for (float x = 0; x < length - 1e-4f; x += kTile) {
      const float x1 = std::min(length, x + kTile);
      builder.AddQuad({x1, 0, z}, {x, 0, z}, {x, 0, z1}, {x1, 0, z1}, wall);          // faces +y
      builder.AddQuad({x, width, z}, {x1, width, z}, {x1, width, z1}, {x, width, z1}, wall);  // faces -y
    }
    for (float y = 0; y < width - 1e-4f; y += kTile) {
      const float y1 = std::min(width, y + kTile);
      builder.AddQuad({0, y, z}, {0, y1, z}, {0, y1, z1}, {0, y, z1}, wall);          // faces +x
      builder.AddQuad({length, y1, z}, {length, y, z}, {length, y, z1}, {length, y1, z1}, wall);  // faces -x
    }
  }
}

std::vector<ShelfRow> LayoutShelfRows(const ShopOptions& o, SimScene* scene) {
  const float d = static_cast<float>(o.shelf_depth_m), aisle = static_cast<float>(o.aisle_width_m);
  const float pitch = aisle + 2 * d;
  const float margin = static_cast<float>(o.room_width_m - o.aisles * pitch) / 2;
  const float x0 = static_cast<float>(o.room_length_m - o.shelf_length_m) / 2;
  const float x1 = x0 + static_cast<float>(o.shelf_length_m);
  std::vector<ShelfRow> rows;
  for (int a = 0; a < o.aisles; ++a) {
    const float y0 = margin + a * pitch;
    rows.push_back({x0, x1, y0, y0 + d, +1});
    rows.push_back({x0, x1, y0 + 2 * d + aisle, y0 + d + aisle, -1});
    const float centre = y0 + d + aisle / 2;
    // The walkway: along the aisle and around the shelf ends, 0.5 m clear of the shelves.
    scene->aisle_paths.push_back({{x0 - 0.5f, centre}, {x1 + 0.5f, centre}});
  }
  return rows;
}

// The shelf frame: back panel, boards, end panels.
void AddShelfFrame(const ShopOptions& o, const ShelfRow& row, int material, MeshBuilder& builder) {
  const float y_lo = std::min(row.y_back, row.y_front), y_hi = std::max(row.y_back, row.y_front);
  const float height = static_cast<float>(o.shelf_height_m), level_h = height / o.shelf_levels;
  const float back_y = row.facing > 0 ? y_lo : y_hi - 0.02f;
  builder.AddBox({row.x0, back_y, 0}, {row.x1, back_y + 0.02f, height}, material);
  for (int level = 0; level <= o.shelf_levels; ++level) {
    const float z = level * level_h;
    builder.AddBox({row.x0, y_lo, std::max(0.0f, z - 0.02f)}, {row.x1, y_hi, z + (level == 0 ? 0.08f : 0.0f)}, material);
  }
  builder.AddBox({row.x0 - 0.03f, y_lo, 0}, {row.x0, y_hi, height}, material);
  builder.AddBox({row.x1, y_lo, 0}, {row.x1 + 0.03f, y_hi, height}, material);
}

// Packages along one level; every front face is an ROI. Runs of look-alike variants are
// placed side by side.
void AddPackages(const ShopOptions& o, const ShelfRow& row, float z_base, float level_h,
                 const std::vector<Product>& products, const std::vector<std::vector<int>>& lookalikes,
                 MeshBuilder& builder, SimScene* scene, std::mt19937& rng) {
  std::uniform_real_distribution<float> width(0.14f, 0.26f), height_fraction(0.55f, 0.85f), gap(0.01f, 0.04f);
  std::uniform_int_distribution<int> pick(0, static_cast<int>(products.size()) - 1);
  std::bernoulli_distribution start_lookalike_run(lookalikes.empty() ? 0.0 : 0.08);
  const float usable = (row.x1 - row.x0) * static_cast<float>(o.package_fill);
  const float depth = static_cast<float>(o.shelf_depth_m) * 0.7f;
  float x = row.x0 + 0.03f;
  std::vector<int> queue;  // products still to place in a look-alike run
  while (x < row.x0 + usable) {
    if (queue.empty() && start_lookalike_run(rng)) queue = lookalikes[pick(rng) % lookalikes.size()];
    const int product_index = queue.empty() ? pick(rng) : queue.front();
    if (!queue.empty()) queue.erase(queue.begin());
    const Product& product = products[product_index];
    const float w = width(rng), h = level_h * height_fraction(rng);
    if (x + w > row.x1 - 0.03f) break;
    const float front = row.y_front - row.facing * 0.01f;  // 1 cm behind the board edge
    const float back = front - row.facing * depth;
    const Eigen::Vector3f lo(x, std::min(front, back), z_base), hi(x + w, std::max(front, back), z_base + h);
    const int roi_id = static_cast<int>(scene->rois.size()) + 1;
    const int side = builder.AddMaterial(product.name + "_side", MeanAlbedo(scene->textures[product.texture]));
    builder.AddBox(lo, hi, side, product.material, row.facing, roi_id);
    SimRoi roi;
    roi.id = roi_id;
    roi.name = fmt::format("{}_{:03d}", product.name, roi_id);
    roi.product = product.name;
    roi.texture = product.texture;
    const float fy = row.facing > 0 ? hi.y() : lo.y();
    // Corners as seen from the aisle: bottom-left, bottom-right, top-right, top-left.
    const float left = row.facing > 0 ? hi.x() : lo.x(), right = row.facing > 0 ? lo.x() : hi.x();
    roi.corners_world[0] = {left, fy, lo.z()};
    roi.corners_world[1] = {right, fy, lo.z()};
    roi.corners_world[2] = {right, fy, hi.z()};
    roi.corners_world[3] = {left, fy, hi.z()};
    scene->rois.push_back(roi);
    x += w + gap(rng);
  }
}

}  // namespace
}  // namespace a3d::sim

namespace a3d::sim {

absl::StatusOr<SimScene> BuildShopScene(const ShopOptions& options) {
  A3D_RETURN_IF_ERROR(options.Validate());
  std::mt19937 rng(options.seed);
  SimScene scene;
  MeshBuilder builder(&scene);
  AddRoomShell(options, builder, rng);
  A3D_ASSIGN_OR_RETURN(auto photos, LoadProductTextures(options.texture_dir, 12, options.seed));
  std::vector<Product> products;
  for (auto& [name, image] : photos) {
    const int texture = builder.AddTexture(name, image);
    products.push_back({name, builder.AddMaterial(name, {1, 1, 1}, texture), texture});
  }
  // Look-alike groups: a base product and two hue-shifted variants of it, as new products.
  std::vector<std::vector<int>> lookalikes;
  for (int g = 0; g < options.lookalike_groups && g < static_cast<int>(photos.size()); ++g) {
    const Product base = products[(g * 7) % photos.size()];
    std::vector<int> group = {(g * 7) % static_cast<int>(photos.size())};
    for (int variant = 1; variant <= 2; ++variant) {
      const std::string name = fmt::format("{}-variant{}", base.name, variant);
      const int texture = builder.AddTexture(name, MakeLookalike(scene.textures[base.texture], variant));
      products.push_back({name, builder.AddMaterial(name, {1, 1, 1}, texture), texture});
      group.push_back(static_cast<int>(products.size()) - 1);
    }
    lookalikes.push_back(group);
  }
  const int shelf_material = builder.AddMaterial("shelf", {0.55f, 0.45f, 0.35f});
  const float level_h = static_cast<float>(options.shelf_height_m) / options.shelf_levels;
  for (const ShelfRow& row : LayoutShelfRows(options, &scene)) {
    AddShelfFrame(options, row, shelf_material, builder);
    for (int level = 0; level < options.shelf_levels; ++level) {
      const float z_base = level * level_h + (level == 0 ? 0.08f : 0.0f);
      AddPackages(options, row, z_base, level_h - (level == 0 ? 0.1f : 0.03f), products, lookalikes, builder, &scene, rng);
    }
  }
  for (float x = 1.0f; x < options.room_length_m; x += 2.0f) {
    for (float y = 1.0f; y < options.room_width_m; y += 2.0f) {
      scene.lights.push_back({{x, y, static_cast<float>(options.ceiling_height_m) - 0.1f}, 4.0f});
    }
  }
  scene.bounds_min = Eigen::Vector3f::Zero();
  scene.bounds_max = Eigen::Vector3f(options.room_length_m, options.room_width_m, options.ceiling_height_m);
  A3D_LOG_INFO("shop scene: {} triangles, {} ROIs, {} textures", scene.mesh.faces.size(), scene.rois.size(),
               scene.textures.size());
  return scene;
}

}  // namespace a3d::sim

#include "core/sim/renderer.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/raycast/raycast_scene.h"
#include "core/util/logging.h"
#include "core/util/status.h"

namespace a3d::sim {
namespace {

constexpr int kMaxSupersampling = 8;
constexpr size_t kRayGridCacheSize = 4;
constexpr float kShadowBiasM = 1e-4f;  // shadow rays start this far off the surface
constexpr int kEncodeTableSize = 4096;

// ------------------------------------------------------------------ colour transfer

float SrgbToLinear(float s) {
  return s <= 0.04045f ? s / 12.92f : std::pow((s + 0.055f) / 1.055f, 2.4f);
}

float LinearToSrgb(float l) {
  return l <= 0.0031308f ? 12.92f * l : 1.055f * std::pow(l, 1 / 2.4f) - 0.055f;
}

// 8-bit sRGB -> linear [0, 1].
const std::array<float, 256>& DecodeTable() {
  static const std::array<float, 256> table = [] {
    std::array<float, 256> t;
    for (int i = 0; i < 256; ++i) t[i] = SrgbToLinear(i / 255.0f);
    return t;
  }();
  return table;
}

// Linear [0, 1] on a 4096-step grid -> 8-bit sRGB (under half a level of error).
const std::array<uint8_t, kEncodeTableSize>& EncodeTable() {
  static const std::array<uint8_t, kEncodeTableSize> table = [] {
    std::array<uint8_t, kEncodeTableSize> t;
    for (int i = 0; i < kEncodeTableSize; ++i) {
      t[i] = static_cast<uint8_t>(std::lround(255 * LinearToSrgb(i / float(kEncodeTableSize - 1))));
    }
    return t;
  }();
  return table;
}

uint8_t EncodeChannel(float linear) {
  const float clamped = std::clamp(linear, 0.0f, 1.0f);  // also maps NaN to 0
  return EncodeTable()[static_cast<int>(clamped * (kEncodeTableSize - 1) + 0.5f)];
}

// Bilinear lookup of a CV_8UC3 BGR texture at (u, v) = (column, row) fraction, in linear
// RGB; clamp-to-edge addressing, texel centres at (i + 0.5) / size.
Eigen::Vector3f SampleTexture(const cv::Mat& texture, const Eigen::Vector2f& uv) {
  const float x = std::clamp(uv.x() * texture.cols - 0.5f, 0.0f, texture.cols - 1.0f);
  const float y = std::clamp(uv.y() * texture.rows - 0.5f, 0.0f, texture.rows - 1.0f);
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const int x1 = std::min(x0 + 1, texture.cols - 1), y1 = std::min(y0 + 1, texture.rows - 1);
  const float fx = x - x0, fy = y - y0;
  const std::array<float, 256>& decode = DecodeTable();
  const auto texel = [&](int row, int col) {
    const cv::Vec3b& bgr = texture.at<cv::Vec3b>(row, col);
    return Eigen::Vector3f(decode[bgr[2]], decode[bgr[1]], decode[bgr[0]]);
  };
  return (1 - fy) * ((1 - fx) * texel(y0, x0) + fx * texel(y0, x1)) +
         fy * ((1 - fx) * texel(y1, x0) + fx * texel(y1, x1));
}

// ------------------------------------------------------------------ rows in parallel

void ParallelForRows(int rows, int threads, const std::function<void(int)>& row_function) {
  if (threads <= 0) threads = std::max(1u, std::thread::hardware_concurrency());
  threads = std::clamp(threads, 1, std::max(rows, 1));
  std::atomic<int> next_row{0};
  const auto worker = [&] {
    for (int y = next_row++; y < rows; y = next_row++) row_function(y);
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& thread : pool) thread.join();
}

// ------------------------------------------------------------------ camera rays

// Unit camera-frame rays of every pixel (zero where the pixel has no ray). Per row: the
// `width` pixel-centre rays, then for supersampling n > 1 the n x n sub-pixel sample rays,
// sample-major (all pixels of sample 0, then of sample 1, ...).
struct RayGrid {
  Camera camera;
  int supersampling = 1;
  int rays_per_row = 0;
  std::vector<Eigen::Vector3f> rays_camera;

  int samples() const { return supersampling > 1 ? supersampling * supersampling : 0; }
  const Eigen::Vector3f* Row(int y) const { return rays_camera.data() + size_t(y) * rays_per_row; }
};

bool SameCamera(const Camera& a, const Camera& b) {
  return a.model == b.model && a.width == b.width && a.height == b.height && a.fx == b.fx &&
         a.fy == b.fy && a.cx == b.cx && a.cy == b.cy && a.distortion == b.distortion;
}

Eigen::Vector3f RayOrZero(const Camera& camera, double x, double y) {
  const std::optional<Eigen::Vector3d> ray = camera.PixelToRay({x, y});
  return ray ? Eigen::Vector3f(ray->cast<float>()) : Eigen::Vector3f::Zero();
}

void FillRayGridRow(int y, RayGrid* grid) {
  const Camera& camera = grid->camera;
  Eigen::Vector3f* out = grid->rays_camera.data() + size_t(y) * grid->rays_per_row;
  for (int x = 0; x < camera.width; ++x) *out++ = RayOrZero(camera, x, y);
  const int n = grid->supersampling;
  for (int s = 0; s < grid->samples(); ++s) {
    const double dx = (s % n + 0.5) / n - 0.5, dy = (s / n + 0.5) / n - 0.5;
    for (int x = 0; x < camera.width; ++x) *out++ = RayOrZero(camera, x + dx, y + dy);
  }
}

std::shared_ptr<const RayGrid> BuildRayGrid(const Camera& camera, int supersampling, int threads) {
  auto grid = std::make_shared<RayGrid>();
  grid->camera = camera;
  grid->supersampling = supersampling;
  grid->rays_per_row = camera.width * (1 + grid->samples());
  grid->rays_camera.resize(size_t(grid->rays_per_row) * camera.height);
  ParallelForRows(camera.height, threads, [&](int y) { FillRayGridRow(y, grid.get()); });
  return grid;
}

// ------------------------------------------------------------------ scene checks

absl::Status CheckMaterials(const SimScene& scene) {
  for (size_t m = 0; m < scene.materials.size(); ++m) {
    const int t = scene.materials[m].texture;
    if (t < -1 || t >= static_cast<int>(scene.textures.size())) {
      return absl::InvalidArgumentError(absl::StrCat("material ", m, " ('", scene.materials[m].name,
                                                     "') has texture ", t, ", scene has ",
                                                     scene.textures.size()));
    }
    if (t >= 0 && (scene.textures[t].empty() || scene.textures[t].type() != CV_8UC3)) {
      return absl::InvalidArgumentError(
          absl::StrCat("texture ", t, " of material ", m, " is empty or not CV_8UC3"));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckScene(const SimScene& scene) {
  const SceneMesh& mesh = scene.mesh;
  if (mesh.uvs.size() != mesh.vertices.size()) {
    return absl::InvalidArgumentError(absl::StrCat("scene mesh has ", mesh.uvs.size(), " UVs for ",
                                                   mesh.vertices.size(), " vertices"));
  }
  if (mesh.face_material.size() != mesh.faces.size()) {
    return absl::InvalidArgumentError(absl::StrCat("scene mesh has ", mesh.face_material.size(),
                                                   " face materials for ", mesh.faces.size(), " faces"));
  }
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const int m = mesh.face_material[f];
    if (m < 0 || m >= static_cast<int>(scene.materials.size())) {
      return absl::InvalidArgumentError(absl::StrCat("scene face ", f, " has material ", m,
                                                     ", scene has ", scene.materials.size()));
    }
  }
  if (!std::isfinite(scene.ambient) || scene.ambient < 0) {
    return absl::InvalidArgumentError(absl::StrCat("scene ambient ", scene.ambient, " is not >= 0"));
  }
  return CheckMaterials(scene);
}

}  // namespace

// ------------------------------------------------------------------ renderer state

namespace {

struct CameraPose {
  Eigen::Matrix3f world_from_camera_rotation;
  Eigen::Vector3f origin_world;
};

// Pointers to one row of each RenderedFrame image.
struct FrameRow {
  cv::Vec3b* colour_bgr;
  float* depth_m;
  int32_t* face_id;
  float* cos_incidence;
};

}  // namespace

struct Renderer::Impl {
  std::unique_ptr<RaycastScene> raycast;
  std::vector<Eigen::Vector2f> uvs;
  std::vector<Eigen::Vector3f> face_normals;
  std::vector<int> face_material;
  std::vector<Material> materials;
  std::vector<cv::Mat> textures;
  std::vector<PointLight> lights;
  float ambient = 0;

  mutable std::mutex cache_mutex;
  mutable std::vector<std::shared_ptr<const RayGrid>> ray_grids;  // most recent last

  std::shared_ptr<const RayGrid> RaysFor(const Camera& camera, int supersampling, int threads) const;
  Eigen::Vector3f Albedo(int face, const Eigen::Vector2f& barycentric_uv) const;
  float Irradiance(const Eigen::Vector3f& p_world, const Eigen::Vector3f& normal, bool shadows) const;
  Eigen::Vector3f Shade(const RayHit& hit, const Eigen::Vector3f& origin_world,
                        const Eigen::Vector3f& direction_world, bool shadows) const;
  void RenderRow(const RayGrid& grid, const CameraPose& pose, const RenderOptions& options,
                 int y, const FrameRow& row) const;
};

std::shared_ptr<const RayGrid> Renderer::Impl::RaysFor(const Camera& camera, int supersampling,
                                                       int threads) const {
  {
    std::lock_guard<std::mutex> lock(cache_mutex);
    for (const auto& grid : ray_grids) {
      if (grid->supersampling == supersampling && SameCamera(grid->camera, camera)) return grid;
    }
  }
  std::shared_ptr<const RayGrid> grid = BuildRayGrid(camera, supersampling, threads);
  std::lock_guard<std::mutex> lock(cache_mutex);
  if (ray_grids.size() >= kRayGridCacheSize) ray_grids.erase(ray_grids.begin());
  ray_grids.push_back(grid);
  return grid;
}

Eigen::Vector3f Renderer::Impl::Albedo(int face, const Eigen::Vector2f& barycentric_uv) const {
  const Material& material = materials[face_material[face]];
  if (material.texture < 0) return material.albedo_rgb;
  const Eigen::Vector3i& f = raycast->faces()[face];
  const float u = barycentric_uv.x(), v = barycentric_uv.y();
  const Eigen::Vector2f uv = (1 - u - v) * uvs[f[0]] + u * uvs[f[1]] + v * uvs[f[2]];
  return SampleTexture(textures[material.texture], uv);
}

// Light arriving at a surface point with unit normal `normal` (facing the viewer), relative
// to a unit-intensity light 1 m away along the normal; ambient included.
float Renderer::Impl::Irradiance(const Eigen::Vector3f& p_world, const Eigen::Vector3f& normal,
                                 bool shadows) const {
  float irradiance = ambient;
  for (const PointLight& light : lights) {
    const Eigen::Vector3f to_light = light.position_world - p_world;
    const float distance2 = to_light.squaredNorm();
    const float distance = std::sqrt(distance2);
    const float cosine = normal.dot(to_light) / distance;
    if (!(cosine > 0)) continue;
    if (shadows && raycast->Occluded(p_world + kShadowBiasM * normal, to_light,
                                     distance - 2 * kShadowBiasM)) {
      continue;
    }
    irradiance += light.intensity * cosine / distance2;
  }
  return irradiance;
}

Eigen::Vector3f Renderer::Impl::Shade(const RayHit& hit, const Eigen::Vector3f& origin_world,
                                      const Eigen::Vector3f& direction_world, bool shadows) const {
  Eigen::Vector3f normal = face_normals[hit.face_id];
  if (normal.dot(direction_world) > 0) normal = -normal;  // two-sided surfaces
  const Eigen::Vector3f p_world = origin_world + hit.distance_m * direction_world;
  return Albedo(hit.face_id, hit.barycentric_uv) * Irradiance(p_world, normal, shadows);
}

// ------------------------------------------------------------------ one row

namespace {

// Whether `hit` counts: something hit no farther than max_depth_m (z-depth; range for rays
// at or behind the image plane).
bool Visible(const RayHit& hit, const Eigen::Vector3f& ray_camera, float max_depth_m) {
  if (!hit.hit()) return false;
  const float limit = ray_camera.z() > 0 ? hit.distance_m * ray_camera.z() : hit.distance_m;
  return limit <= max_depth_m;
}

cv::Vec3b EncodeBgr(const Eigen::Vector3f& linear_rgb) {
  return {EncodeChannel(linear_rgb.z()), EncodeChannel(linear_rgb.y()), EncodeChannel(linear_rgb.x())};
}

FrameRow RowOf(RenderedFrame* frame, int y) {
  return {frame->colour_bgr.ptr<cv::Vec3b>(y), frame->depth_m.ptr<float>(y),
          frame->face_id.ptr<int32_t>(y), frame->cos_incidence.ptr<float>(y)};
}

}  // namespace

void Renderer::Impl::RenderRow(const RayGrid& grid, const CameraPose& pose,
                               const RenderOptions& options, int y, const FrameRow& row) const {
  const int width = grid.camera.width;
  const Eigen::Vector3f* rays_camera = grid.Row(y);
  std::vector<Eigen::Vector3f> origins(grid.rays_per_row, pose.origin_world);
  std::vector<Eigen::Vector3f> directions(grid.rays_per_row);
  for (int i = 0; i < grid.rays_per_row; ++i) {
    directions[i] = pose.world_from_camera_rotation * rays_camera[i];
  }
  std::vector<RayHit> hits;
  raycast->CastBatch(origins, directions, &hits);
  const auto colour_of = [&](int i) -> Eigen::Vector3f {
    if (!Visible(hits[i], rays_camera[i], options.max_depth_m)) return Eigen::Vector3f::Zero();
    return Shade(hits[i], pose.origin_world, directions[i], options.shadows);
  };
  for (int x = 0; x < width; ++x) {
    const bool visible = Visible(hits[x], rays_camera[x], options.max_depth_m);
    const float z = rays_camera[x].z();
    row.depth_m[x] = visible && z > 0 ? hits[x].distance_m * z : 0.0f;
    row.face_id[x] = visible ? hits[x].face_id : -1;
    row.cos_incidence[x] = visible ? std::abs(face_normals[hits[x].face_id].dot(directions[x])) : 0.0f;
    if (grid.samples() == 0) {
      row.colour_bgr[x] = EncodeBgr(colour_of(x));
      continue;
    }
    Eigen::Vector3f sum = Eigen::Vector3f::Zero();
    for (int s = 0; s < grid.samples(); ++s) sum += colour_of(width * (1 + s) + x);
    row.colour_bgr[x] = EncodeBgr(sum / static_cast<float>(grid.samples()));
  }
}

Renderer::Renderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Renderer::~Renderer() = default;

absl::StatusOr<std::unique_ptr<Renderer>> Renderer::Create(const SimScene& scene) {
  A3D_RETURN_IF_ERROR(Annotate(CheckScene(scene), "creating the renderer"));
  auto impl = std::make_unique<Impl>();
  A3D_ASSIGN_OR_RETURN(impl->raycast, RaycastScene::Create(scene.mesh.vertices, scene.mesh.faces));
  TriangleMesh geometry;
  geometry.vertices = scene.mesh.vertices;
  geometry.faces = scene.mesh.faces;
  for (int f = 0; f < static_cast<int>(geometry.faces.size()); ++f) {
    impl->face_normals.push_back(FaceNormal(geometry, f));
  }
  impl->uvs = scene.mesh.uvs;
  impl->face_material = scene.mesh.face_material;
  impl->materials = scene.materials;
  impl->textures = scene.textures;
  impl->lights = scene.lights;
  impl->ambient = scene.ambient;
  return std::unique_ptr<Renderer>(new Renderer(std::move(impl)));
}

RenderedFrame Renderer::Render(const Camera& camera, const Rigid3d& world_from_camera,
                               const RenderOptions& options) const {
  A3D_CHECK(options.Validate().ok());
  A3D_CHECK(camera.Validate().ok());
  const std::shared_ptr<const RayGrid> grid =
      impl_->RaysFor(camera, options.supersampling, options.threads);
  RenderedFrame frame;
  frame.colour_bgr.create(camera.height, camera.width, CV_8UC3);
  frame.depth_m.create(camera.height, camera.width, CV_32F);
  frame.face_id.create(camera.height, camera.width, CV_32S);
  frame.cos_incidence.create(camera.height, camera.width, CV_32F);
  const CameraPose pose{world_from_camera.rotation.toRotationMatrix().cast<float>(),
                        world_from_camera.translation.cast<float>()};
  ParallelForRows(camera.height, options.threads, [&](int y) {
    impl_->RenderRow(*grid, pose, options, y, RowOf(&frame, y));
  });
  return frame;
}

const RaycastScene& Renderer::raycast_scene() const { return *impl_->raycast; }

absl::Status RenderOptions::Validate() const {
  if (supersampling < 1 || supersampling > kMaxSupersampling) {
    return absl::InvalidArgumentError(absl::StrCat("render supersampling ", supersampling,
                                                   " is not in 1..", kMaxSupersampling));
  }
  if (!(max_depth_m > 0)) {
    return absl::InvalidArgumentError(absl::StrCat("render max_depth_m ", max_depth_m, " is not > 0"));
  }
  if (threads < 0) return absl::InvalidArgumentError("render threads must be >= 0");
  return absl::OkStatus();
}

}  // namespace a3d::sim

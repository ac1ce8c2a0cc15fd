// Frame times of the ray-casting renderer on a ~52k-triangle box grid with textures and
// four lights: 640x480 pinhole (RGB-D scan camera) and 1280x960 fisheye (ETG scene
// camera), supersampling 1 and 2, shadows off and on, on all cores and on one thread (the
// per-core cost, less sensitive to a shared machine). The camera-ray grid is built in the
// first (untimed warm-up) frame and cached, as when rendering a sequence.
#include <benchmark/benchmark.h>

#include "bench/box_grid.h"
#include "core/sim/renderer.h"

namespace a3d::sim {
namespace {

cv::Mat StripeTexture(int index) {
  cv::Mat texture(256, 256, CV_8UC3);
  for (int y = 0; y < 256; ++y) {
    for (int x = 0; x < 256; ++x) {
      const bool stripe = ((x + y * index) / 32) % 2 == 0;
      texture.at<cv::Vec3b>(y, x) = stripe ? cv::Vec3b(40 * index, 200, 90) : cv::Vec3b(230, 80 + 20 * index, 30);
    }
  }
  return texture;
}

SimScene BenchScene() {
  const bench::BoxGrid grid = bench::MakeBoxGrid(22, 3);
  SimScene scene;
  scene.mesh.vertices = grid.mesh.vertices;
  scene.mesh.faces = grid.mesh.faces;
  scene.mesh.uvs = grid.uvs;
  scene.materials.push_back({"floor", {0.6f, 0.55f, 0.5f}, -1});
  for (int t = 0; t < 4; ++t) {
    scene.textures.push_back(StripeTexture(t));
    scene.materials.push_back({"box", {0.7f, 0.7f, 0.7f}, t});
  }
  for (int box : grid.face_box) {
    scene.mesh.face_material.push_back(box < 0 ? 0 : 1 + box % 4);
    scene.mesh.face_roi.push_back(-1);
  }
  for (const Eigen::Vector3f& p : {Eigen::Vector3f(2, 2, 2.8f), Eigen::Vector3f(8, 2, 2.8f),
                                   Eigen::Vector3f(2, 8, 2.8f), Eigen::Vector3f(8, 8, 2.8f)}) {
    scene.lights.push_back({p, 4.0f});
  }
  scene.ambient = 0.3f;
  return scene;
}

const Renderer& BenchRenderer() {
  static const std::unique_ptr<Renderer> renderer = std::move(Renderer::Create(BenchScene()).value());
  return *renderer;
}

// At (-1, -1, 1.6) looking at the grid centre; OpenCV axes (x right, y down, z forward).
Rigid3d BenchPose() {
  const Eigen::Vector3d eye(-1, -1, 1.6);
  const Eigen::Vector3d forward = (Eigen::Vector3d(5.5, 5.5, 0) - eye).normalized();
  const Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitZ()).normalized();
  Eigen::Matrix3d world_from_camera;
  world_from_camera << right, forward.cross(right), forward;
  return Rigid3d(Eigen::Quaterniond(world_from_camera), eye);
}

Camera BenchCamera(bool fisheye) {
  if (!fisheye) return Camera::Pinhole(640, 480, 525, 525, 319.5, 239.5);
  Camera camera = Camera::Pinhole(1280, 960, 420, 420, 639.5, 479.5);
  camera.model = CameraModelType::kOpenCvFisheye;
  camera.distortion = {0.02, -0.005, 0.001, -0.0002};
  return camera;
}

void BM_Render(benchmark::State& state) {
  const Renderer& renderer = BenchRenderer();
  const Camera camera = BenchCamera(state.range(0) != 0);
  RenderOptions options;
  options.supersampling = static_cast<int>(state.range(1));
  options.shadows = state.range(2) != 0;
  options.threads = static_cast<int>(state.range(3));
  renderer.Render(camera, BenchPose(), options);  // warm-up: builds the ray grid
  for (auto _ : state) {
    RenderedFrame frame = renderer.Render(camera, BenchPose(), options);
    benchmark::DoNotOptimize(frame.colour_bgr.data);
  }
  state.SetItemsProcessed(state.iterations() * camera.width * camera.height);
  state.SetLabel(std::to_string(camera.width) + "x" + std::to_string(camera.height) +
                 (state.range(0) ? " fisheye" : " pinhole") + " ss" + std::to_string(options.supersampling) +
                 (options.shadows ? " shadows" : "") +
                 (options.threads == 0 ? " all cores" : " " + std::to_string(options.threads) + " thread"));
}

BENCHMARK(BM_Render)
    ->ArgNames({"fisheye", "ss", "shadows", "threads"})
    ->ArgsProduct({{0, 1}, {1, 2}, {0}, {0, 1}})
    ->Args({0, 1, 1, 0})
    ->Args({1, 1, 1, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace a3d::sim

BENCHMARK_MAIN();

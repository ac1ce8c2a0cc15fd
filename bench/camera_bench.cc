// Projection and pixel-to-ray cost per camera model: gaze casting calls PixelToRay once per
// gaze sample and localization calls Project for every landmark candidate.
#include <random>

#include <benchmark/benchmark.h>

#include "core/camera/camera.h"

namespace a3d {
namespace {

Camera MakeCamera(CameraModelType model) {
  Camera camera = Camera::Pinhole(1600, 1200, 888.4, 888.4, 805.1, 618.6);
  camera.model = model;
  if (model == CameraModelType::kOpenCvRadTan) {
    camera.distortion = {-0.1302, 0.1085, 7.7e-05, -1.99e-04, 3.5e-05, 0.1697, 0.0522, 0.0249};
  } else if (model == CameraModelType::kOpenCvFisheye) {
    camera.distortion = {0.05, -0.01, 0.002, -0.0005};
  }
  return camera;
}

std::vector<Eigen::Vector2d> Pixels(int count) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> x(160, 1440), y(120, 1080);
  std::vector<Eigen::Vector2d> pixels;
  for (int i = 0; i < count; ++i) pixels.emplace_back(x(rng), y(rng));
  return pixels;
}

void BM_PixelToRay(benchmark::State& state) {
  const Camera camera = MakeCamera(static_cast<CameraModelType>(state.range(0)));
  const std::vector<Eigen::Vector2d> pixels = Pixels(1024);
  size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(camera.PixelToRay(pixels[i++ & 1023]));
  }
  state.SetItemsProcessed(state.iterations());
  state.SetLabel(std::string(CameraModelName(camera.model)));
}

void BM_Project(benchmark::State& state) {
  const Camera camera = MakeCamera(static_cast<CameraModelType>(state.range(0)));
  std::vector<Eigen::Vector3d> points;
  for (const Eigen::Vector2d& pixel : Pixels(1024)) points.push_back(*camera.PixelToRay(pixel) * 2.0);
  size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(camera.Project(points[i++ & 1023]));
  }
  state.SetItemsProcessed(state.iterations());
  state.SetLabel(std::string(CameraModelName(camera.model)));
}

BENCHMARK(BM_PixelToRay)->DenseRange(0, 2);
BENCHMARK(BM_Project)->DenseRange(0, 2);

}  // namespace
}  // namespace a3d

BENCHMARK_MAIN();

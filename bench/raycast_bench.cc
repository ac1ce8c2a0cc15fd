// Ray casting throughput on a ~52k-triangle box grid: single rays (rtcIntersect1, Cast)
// against 16-ray packets (rtcIntersect16, CastBatch), for coherent camera rays (a 640x480
// pinhole grid, rows in order) and incoherent rays (random origins and directions), and
// closest-point queries. Items are rays (or queries).
#include <random>

#include <Eigen/Geometry>
#include <benchmark/benchmark.h>

#include "bench/box_grid.h"
#include "core/raycast/raycast_scene.h"

namespace a3d {
namespace {

const RaycastScene& Scene() {
  static const std::unique_ptr<RaycastScene> scene =
      std::move(RaycastScene::Create(bench::MakeBoxGrid(22, 3).mesh).value());
  return *scene;
}

struct Rays {
  std::vector<Eigen::Vector3f> origins, directions;
};

// A 640x480 pinhole (fx = 525) at (-1, -1, 1.6) looking at the grid centre, rows in order.
Rays CameraRays() {
  const Eigen::Vector3f eye(-1, -1, 1.6f), forward = (Eigen::Vector3f(5.5f, 5.5f, 0) - eye).normalized();
  const Eigen::Vector3f right = forward.cross(Eigen::Vector3f::UnitZ()).normalized();
  const Eigen::Vector3f down = forward.cross(right);
  Rays rays;
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x) {
      rays.origins.push_back(eye);
      rays.directions.push_back(forward + right * ((x - 319.5f) / 525) + down * ((y - 239.5f) / 525));
    }
  }
  return rays;
}

Rays RandomRays(int count) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> x(-1, 11.5f), z(0, 2);
  std::normal_distribution<float> gaussian;
  Rays rays;
  for (int i = 0; i < count; ++i) {
    rays.origins.emplace_back(x(rng), x(rng), z(rng));
    rays.directions.emplace_back(gaussian(rng), gaussian(rng), gaussian(rng));
  }
  return rays;
}

const Rays& RaysFor(int coherent) {
  static const Rays camera = CameraRays(), random = RandomRays(640 * 480);
  return coherent ? camera : random;
}

void BM_CastSingle(benchmark::State& state) {
  const RaycastScene& scene = Scene();
  const Rays& rays = RaysFor(state.range(0));
  for (auto _ : state) {
    for (size_t i = 0; i < rays.origins.size(); ++i) {
      benchmark::DoNotOptimize(scene.Cast(rays.origins[i], rays.directions[i]));
    }
  }
  state.SetItemsProcessed(state.iterations() * rays.origins.size());
  state.SetLabel(state.range(0) ? "coherent" : "incoherent");
}

void BM_CastBatch(benchmark::State& state) {
  const RaycastScene& scene = Scene();
  const Rays& rays = RaysFor(state.range(0));
  std::vector<RayHit> hits;
  for (auto _ : state) {
    scene.CastBatch(rays.origins, rays.directions, &hits);
    benchmark::DoNotOptimize(hits.data());
  }
  state.SetItemsProcessed(state.iterations() * rays.origins.size());
  state.SetLabel(state.range(0) ? "coherent" : "incoherent");
}

void BM_Closest(benchmark::State& state) {
  const RaycastScene& scene = Scene();
  const Rays& rays = RaysFor(0);
  size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(scene.Closest(rays.origins[i++ % rays.origins.size()]));
  }
  state.SetItemsProcessed(state.iterations());
}

BENCHMARK(BM_CastSingle)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_CastBatch)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Closest);

}  // namespace
}  // namespace a3d

BENCHMARK_MAIN();

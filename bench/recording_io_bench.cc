// Neutral-format write and read throughput on a one-hour, 200 Hz binocular recording
// (720,000 gaze samples): the size a lab uploads per participant session.
#include <filesystem>
#include <random>

#include <benchmark/benchmark.h>

#include "core/capture/recording_io.h"

namespace a3d {
namespace {

Recording MakeHourRecording(int samples) {
  Recording recording;
  recording.source_format = "bench";
  recording.scene_camera = Camera::Pinhole(1600, 1200, 888.4, 888.4, 805.1, 618.6);
  recording.scene_video.width = 1600;
  recording.scene_video.height = 1200;
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0, 30);
  for (int i = 0; i < samples; ++i) {
    GazeSample sample;
    sample.timestamp_ns = int64_t{5'000'000} * i;
    sample.valid = i % 50 != 0;
    if (sample.valid) sample.gaze_px = {800 + noise(rng), 600 + noise(rng)};
    EyeSample eye;
    eye.valid = sample.valid;
    eye.pupil_diameter_mm = 3.2;
    sample.left = eye;
    sample.right = eye;
    recording.gaze.push_back(sample);
  }
  return recording;
}

std::filesystem::path BenchDir() {
  return std::filesystem::temp_directory_path() / ("a3d_bench_" + std::to_string(std::random_device()()));
}

void BM_WriteNeutral(benchmark::State& state) {
  const Recording recording = MakeHourRecording(static_cast<int>(state.range(0)));
  const std::filesystem::path dir = BenchDir();
  for (auto _ : state) {
    const absl::Status status = WriteNeutralRecording(recording, dir, {.overwrite = true});
    if (!status.ok()) state.SkipWithError(std::string(status.message()).c_str());
  }
  std::filesystem::remove_all(dir);
  state.SetItemsProcessed(state.iterations() * state.range(0));
}

void BM_ReadNeutral(benchmark::State& state) {
  const std::filesystem::path dir = BenchDir();
  const absl::Status written = WriteNeutralRecording(MakeHourRecording(static_cast<int>(state.range(0))), dir);
  if (!written.ok()) {
    state.SkipWithError(std::string(written.message()).c_str());
    return;
  }
  for (auto _ : state) {
    auto recording = ReadNeutralRecording(dir);
    if (!recording.ok()) state.SkipWithError("read failed");
    benchmark::DoNotOptimize(recording);
  }
  std::filesystem::remove_all(dir);
  state.SetItemsProcessed(state.iterations() * state.range(0));
}

BENCHMARK(BM_WriteNeutral)->Arg(720'000)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_ReadNeutral)->Arg(720'000)->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace
}  // namespace a3d

BENCHMARK_MAIN();

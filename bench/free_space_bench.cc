// The free-space carve on one scan (core/fusion/free_space.h): ms per frame, cells, blocks
// and file size, and the grid written for map-gaze (--out), so a mesh fused before the grid
// existed gets one without fusing again. Prints one JSON object.
//
//   build/bench/free_space_bench --scan DIR --trajectory TUM --out FILE
//                                [--frame-stride 1] [--pixel-stride 4] [--cell-m 0.02]
//
// A plain harness rather than Google Benchmark: one carve is a long stateful run.

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "core/fusion/free_space.h"
#include "core/scan/association.h"
#include "core/scan/scan_reader.h"
#include "core/scan/tum_format.h"
#include "bench/bench_stats.h"

namespace {

using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

using ::a3d::bench::Median;

int Fail(const absl::Status& status) {
  std::cerr << "free_space_bench: " << status << "\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Carve a scan's free space (map-gaze's check of rays through mesh holes)"};
  std::string scan_dir, trajectory_path, out_path;
  int frame_stride = 1;
  a3d::fusion::FreeSpaceOptions options;
  app.add_option("--scan", scan_dir, "Scan folder")->required();
  app.add_option("--trajectory", trajectory_path, "TUM poses (the model's)")->required();
  app.add_option("--out", out_path, "Write the grid here (free_space.bin)");
  app.add_option("--frame-stride", frame_stride, "Every n-th frame")->check(CLI::Range(1, 1000));
  app.add_option("--pixel-stride", options.pixel_stride, "Every n-th pixel in x and y")->check(CLI::Range(1, 64));
  app.add_option("--cell-m", options.cell_size_m, "Cell edge, metres")->check(CLI::Range(0.005, 0.5));
  CLI11_PARSE(app, argc, argv);

  absl::StatusOr<a3d::RgbdScan> scan = a3d::ReadScan(scan_dir);
  if (!scan.ok()) return Fail(scan.status());
  absl::StatusOr<std::vector<a3d::TimedPose>> trajectory = a3d::ReadTumTrajectory(trajectory_path);
  if (!trajectory.ok()) return Fail(trajectory.status());
  const std::vector<std::optional<a3d::Rigid3d>> poses = a3d::PosesOfFrames(scan->frames, *trajectory, 10'000'000);
  a3d::fusion::FreeSpaceGrid grid(options);
  std::vector<double> carve_ms;
  double read_s = 0;
  for (size_t i = 0; i < scan->frames.size(); i += frame_stride) {
    if (!poses[i]) continue;
    const auto read_start = Clock::now();
    absl::StatusOr<a3d::features::DepthImage> depth =
        a3d::features::ReadDepthImage(scan->root / scan->frames[i].depth_path, scan->depth_scale);
    if (!depth.ok()) return Fail(depth.status());
    const auto carve_start = Clock::now();
    read_s += std::chrono::duration<double>(carve_start - read_start).count();
    const absl::Status carved = grid.Carve(*depth, scan->camera, *poses[i]);
    if (!carved.ok()) return Fail(carved);
    carve_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - carve_start).count());
    if (carve_ms.size() % 500 == 0) std::cerr << "carved " << carve_ms.size() << " frames\n";
  }
  json out = {{"frames_carved", carve_ms.size()},
              {"cell_size_m", options.cell_size_m},
              {"pixel_stride", options.pixel_stride},
              {"carve_ms_per_frame_median", Median(carve_ms)},
              {"carve_s_total", [&] { double s = 0; for (double ms : carve_ms) s += ms / 1000; return s; }()},
              {"read_s_total", read_s},
              {"free_cells", grid.free_cells()},
              {"blocks", grid.blocks()}};
  if (!out_path.empty()) {
    const absl::Status written = grid.Write(out_path);
    if (!written.ok()) return Fail(written);
    out["file_bytes"] = std::filesystem::file_size(out_path);
  }
  std::cout << out.dump(2) << "\n";
  return 0;
}

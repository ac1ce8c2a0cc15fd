// detect-rois' detector on a scan's HD video (issue 8): per-frame time (median over frames,
// after `--repeats` passes), frames per second, the index build, and the detections kept.
// Timed by a plain JSON-printing harness: the unit is a whole frame of seconds, not a loop.
//
//   build/bench/roi_detection_bench --scan DATA/scan --definitions DATA/references/roi_definitions.json \
//       [--frames 30] [--stride 3] [--repeats 1] [--no-tilts]
#include <algorithm>
#include <chrono>
#include <iostream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "core/roi/roi_definitions.h"
#include "core/roi/roi_detection.h"
#include "core/scan/scan_reader.h"
#include "bench/bench_stats.h"

namespace {

using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

using ::a3d::bench::Median;

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ROI detection speed on a scan's HD video"};
  std::string scan_dir, definitions_path;
  int frames = 30, stride = 3, repeats = 1;
  bool no_tilts = false;
  app.add_option("--scan", scan_dir, "scan folder (hd_rgb.txt, else rgb.txt)")->required();
  app.add_option("--definitions", definitions_path, "roi_definitions.json")->required();
  app.add_option("--frames", frames, "frames to time");
  app.add_option("--stride", stride, "take every n-th frame");
  app.add_option("--repeats", repeats, "passes over the frames");
  app.add_flag("--no-tilts", no_tilts, "no affine simulation of the references (simulated_tilts = {1})");
  CLI11_PARSE(app, argc, argv);

  auto definitions = a3d::roi::ReadRoiDefinitionsJson(definitions_path);
  if (!definitions.ok()) return std::cerr << definitions.status() << "\n", 1;
  auto references = a3d::roi::LoadRoiReferences(*definitions);
  if (!references.ok()) return std::cerr << references.status() << "\n", 1;
  auto scan = a3d::ReadScan(scan_dir);
  if (!scan.ok()) return std::cerr << scan.status() << "\n", 1;
  const std::vector<a3d::TimedFile>& video = scan->hd && !scan->hd->images.empty() ? scan->hd->images : scan->rgb;
  a3d::roi::RoiDetectorOptions options;
  if (no_tilts) options.simulated_tilts = {1.0};
  const auto build_start = Clock::now();
  auto detector = a3d::roi::RoiDetector::Create(*std::move(references), options);
  if (!detector.ok()) return std::cerr << detector.status() << "\n", 1;
  const double build_s = SecondsSince(build_start);

  std::vector<a3d::features::RgbImage> images;
  for (size_t i = 0; i < video.size() && static_cast<int>(images.size()) < frames; i += stride) {
    auto image = a3d::features::ReadRgbImage(scan->root / video[i].path);
    if (!image.ok()) return std::cerr << image.status() << "\n", 1;
    images.push_back(*std::move(image));
  }
  std::vector<double> frame_s;
  int64_t kept = 0;
  for (int r = 0; r < repeats; ++r) {
    for (size_t i = 0; i < images.size(); ++i) {
      const auto start = Clock::now();
      auto result = (*detector)->Detect(images[i], static_cast<int64_t>(i), 0);
      frame_s.push_back(SecondsSince(start));
      if (!result.ok()) return std::cerr << result.status() << "\n", 1;
      if (r == 0)
        for (const auto& d : result->detections) kept += d.rejection == a3d::roi::RejectionReason::kNone;
    }
  }
  const double median_s = Median(frame_s);
  const nlohmann::json out = {{"scan", scan_dir},
                              {"frames", images.size()},
                              {"frame_size", images.empty() ? "" : std::to_string(images[0].width) + "x" +
                                                                       std::to_string(images[0].height)},
                              {"references", (*detector)->references().size()},
                              {"simulated_tilts", options.simulated_tilts},
                              {"index_build_s", build_s},
                              {"frame_ms_median", 1e3 * median_s},
                              {"fps", median_s > 0 ? 1.0 / median_s : 0.0},
                              {"candidates_kept_before_temporal_filter", kept}};
  std::cout << out.dump(2) << "\n";
  return 0;
}

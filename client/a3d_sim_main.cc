// a3d-sim: writes a complete, deterministic synthetic shop-floor capture (RGB-D scan, ETG
// recordings, ground truth, references, previews). Exit status: 0 success, 1 bad config
// or failure, 2 usage error.

#include <chrono>
#include <cstdio>
#include <iostream>

#include <CLI/CLI.hpp>

#include "core/sim/generator.h"
#include "core/sim/sim_config.h"
#include "core/util/logging.h"

namespace {

// Prints "stage: NN %" to stderr when the percentage or the stage changes.
a3d::Progress ConsoleProgress() {
  auto last = std::make_shared<std::pair<int, std::string>>(-1, "");
  return a3d::Progress(
      [last](double fraction, std::string_view stage) {
        const int percent = static_cast<int>(fraction * 100);
        if (percent == last->first && stage == last->second) return;
        *last = {percent, std::string(stage)};
        std::fprintf(stderr, "\r%-20.*s %3d %%", static_cast<int>(stage.size()), stage.data(), percent);
        if (percent == 100) std::fprintf(stderr, "\n");
      },
      nullptr);
}

}  // namespace

int main(int argc, char** argv) {
  a3d::InitLoggingFromEnvironment();
  CLI::App app{"a3d-sim: synthetic shop-floor capture with ground truth"};
  std::string preset = "small", config_file, out;
  uint32_t seed = 1;
  bool overwrite = false;
  app.add_option("--preset", preset, "small (one aisle, fast) or paper (about 8 x 20 m)")->default_val("small");
  app.add_option("--seed", seed, "Random seed; the same seed gives the same capture")->default_val(1);
  app.add_option("--config", config_file, "JSON file overriding preset values (see docs/formats.md)");
  app.add_option("--out", out, "Output folder (must not exist unless --overwrite)")->required();
  app.add_flag("--overwrite", overwrite, "Replace an existing output folder");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& error) {
    return app.exit(error) == 0 ? 0 : 2;
  }
  absl::StatusOr<a3d::sim::SimConfig> config = a3d::sim::PresetConfig(preset, seed);
  absl::Status status = config.status();
  if (status.ok() && !config_file.empty()) status = a3d::sim::ApplyConfigFile(config_file, &*config);
  if (status.ok()) status = config->Validate();
  const auto start = std::chrono::steady_clock::now();
  if (status.ok()) status = a3d::sim::GenerateCapture(*config, out, {.overwrite = overwrite}, ConsoleProgress());
  if (!status.ok()) {
    std::cerr << "a3d-sim: error: " << status.message() << "\n";
    return 1;
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::cerr << "a3d-sim: wrote " << out << " in " << seconds << " s\n";
  return 0;
}

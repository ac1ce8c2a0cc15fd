#pragma once
// a3d-sim's engine: writes one complete synthetic capture (scan, ETG recordings, ground
// truth, references, previews) of a procedurally built shop floor. See docs/formats.md,
// "Synthetic capture".

#include <filesystem>

#include "absl/status/status.h"
#include "core/sim/sim_config.h"
#include "core/util/progress.h"

namespace a3d::sim {

struct GenerateOptions {
  bool overwrite = false;  // replace an existing output folder (never mixed with old files)
};

// Renders into a hidden sibling folder and renames it to `out_dir` at the end: a failure
// or cancellation leaves nothing half-written. Validates `config` before any rendering.
absl::Status GenerateCapture(const SimConfig& config, const std::filesystem::path& out_dir,
                             const GenerateOptions& options, const Progress& progress);

}  // namespace a3d::sim

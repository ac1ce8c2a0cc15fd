#pragma once
// A small generated shop scan for the model builder's and the localizer's tests: one aisle
// of 2.5 m walked there and back (a revisit), rendered by a3d-sim in seconds.

#include <filesystem>

#include "absl/status/statusor.h"
#include "core/scan/scan.h"
#include "core/sim/sim_config.h"

namespace a3d::slam {

// At 15 Hz (half the sensor rate, with turns slowed to match) and a quarter of the Kinect
// resolution (320x240), with no ETG participants.
absl::StatusOr<sim::SimConfig> RevisitConfig();

// Renders the revisit capture into `data` and reads its scan.
absl::StatusOr<RgbdScan> GenerateRevisitScan(const std::filesystem::path& data);

}  // namespace a3d::slam

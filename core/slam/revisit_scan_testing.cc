#include "core/slam/revisit_scan_testing.h"

#include "core/scan/scan_reader.h"
#include "core/sim/generator.h"
#include "core/util/status.h"

namespace a3d::slam {

absl::StatusOr<sim::SimConfig> RevisitConfig() {
  A3D_ASSIGN_OR_RETURN(sim::SimConfig config, sim::PresetConfig("small", 7));
  config.shop.room_length_m = 5.0;  // the aisle ends 0.75 m from the wall: inside depth range
  config.shop.shelf_length_m = 2.5;
  config.scan_path.passes = 2;
  config.scan_path.speed_m_s = 0.4;
  config.scan.rate_hz = 15;
  config.scan_path.turn_rate_deg_s = 30;  // per frame, the turns of a 30 Hz scan at 45 deg/s
  config.scan.camera = Camera::Pinhole(320, 240, 262.5, 262.5, 159.5, 119.5);
  config.hd.rate_hz = 1;
  config.etg.participants = 0;
  return config;
}

absl::StatusOr<RgbdScan> GenerateRevisitScan(const std::filesystem::path& data) {
  A3D_ASSIGN_OR_RETURN(const sim::SimConfig config, RevisitConfig());
  A3D_RETURN_IF_ERROR(sim::GenerateCapture(config, data, {}, {}));
  return ReadScan(data / "scan");
}

}  // namespace a3d::slam

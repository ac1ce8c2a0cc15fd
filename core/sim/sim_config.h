#pragma once
// Everything a3d-sim is told: a preset ("small", "paper") with optional overrides from a
// JSON config. Unknown keys and impossible values are errors before anything is rendered.

#include <cstdint>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "core/camera/camera.h"
#include "core/geometry/rigid3.h"
#include "core/sim/depth_model.h"
#include "core/sim/imu_model.h"
#include "core/sim/scene_builder.h"
#include "core/sim/trajectories.h"

namespace a3d::sim {

struct ScanStreamConfig {
  Camera camera = Camera::Pinhole(640, 480, 525, 525, 319.5, 239.5);
  double rate_hz = 30;
  int supersampling = 1;
};

struct HdStreamConfig {
  Camera camera = Camera::Pinhole(1280, 720, 1000, 1000, 639.5, 359.5);
  double rate_hz = 10;
  // The HD camera sits 6 cm right of the RGB-D colour camera, axes parallel.
  Rigid3d rgb_from_hd = Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.06, 0, 0));
  int supersampling = 1;
};

struct EtgConfig {
  int participants = 1;
  Camera camera;              // wide-angle fisheye, set by the presets
  double video_fps = 24;
  double gaze_rate_hz = 30;
  double max_duration_s = 0;  // 0: the whole plan
  double motion_blur = 1.0;   // exposure as a fraction of the frame interval (0 = off)
  double exposure_variation = 0.15;  // relative gain excursions
  double sensor_noise = 3.0;  // Gaussian, 8-bit levels
  int supersampling = 1;
  // The eye tracker's measurement error (core/sim/eye_model.h): per-sample Gaussian noise and
  // a constant calibration bias (yaw, pitch). All 0 gives noise-free gaze, as issue 7's
  // gaze-mapping measurement asks.
  double gaze_noise_deg = 0.25;
  double gaze_bias_yaw_deg = 0.4;
  double gaze_bias_pitch_deg = -0.3;
  ImuOptions imu;  // the glasses' gyroscope and accelerometer (core/sim/imu_model.h)
  ParticipantOptions participant;
};

struct SimConfig {
  std::string preset = "small";
  uint32_t seed = 1;
  ShopOptions shop;
  ScanPathOptions scan_path;
  ScanStreamConfig scan;
  HdStreamConfig hd;
  DepthSensorOptions depth;
  EtgConfig etg;

  absl::Status Validate() const;
};

// "small": one aisle, generated in well under 2 minutes on 2 cores; "paper": about 8 x 20 m
// with four aisles, as in the paper's shop floor.
absl::StatusOr<SimConfig> PresetConfig(const std::string& preset, uint32_t seed);

// Applies the keys of a config JSON object ({"shop": {...}, "scan": {...}, ...}) on top of
// `config`. `source` names the file in errors ("config.json: unknown key 'etg.fsp'").
absl::Status ApplyConfigJson(const nlohmann::json& overrides, const std::string& source, SimConfig* config);
absl::Status ApplyConfigFile(const std::filesystem::path& path, SimConfig* config);

// The effective configuration, written next to the data so a run can be repeated.
nlohmann::json ConfigToJson(const SimConfig& config);

}  // namespace a3d::sim

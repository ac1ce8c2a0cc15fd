#include "core/sim/sim_config.h"

#include <functional>
#include <map>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d::sim {
using json = nlohmann::json;

namespace {

Camera EtgFisheye() {
  // A ~100 degree horizontal field of view scene camera at 1280x960.
  Camera camera = Camera::Pinhole(1280, 960, 560, 560, 639.5, 479.5);
  camera.model = CameraModelType::kOpenCvFisheye;
  camera.distortion = {0.03, -0.01, 0.002, -0.0005};
  return camera;
}

// A key of a config section: how to apply a value to it and how to read it back. One
// table serves both ApplyConfigJson and ConfigToJson, so they cannot drift apart.
struct Field {
  std::function<void(const json&)> set;
  std::function<json()> get;
};
using Section = std::map<std::string, Field>;

template <typename T>
Field Set(T* field) {
  return {[field](const json& value) { *field = value.get<T>(); }, [field] { return json(*field); }};
}

std::map<std::string, Section> Sections(SimConfig* c) {
  return {
      {"", {{"seed", Set(&c->seed)}}},
      {"shop",
       {{"room_length_m", Set(&c->shop.room_length_m)}, {"room_width_m", Set(&c->shop.room_width_m)},
        {"ceiling_height_m", Set(&c->shop.ceiling_height_m)}, {"aisles", Set(&c->shop.aisles)},
        {"aisle_width_m", Set(&c->shop.aisle_width_m)}, {"shelf_length_m", Set(&c->shop.shelf_length_m)},
        {"shelf_depth_m", Set(&c->shop.shelf_depth_m)}, {"shelf_height_m", Set(&c->shop.shelf_height_m)},
        {"shelf_levels", Set(&c->shop.shelf_levels)}, {"package_fill", Set(&c->shop.package_fill)},
        {"lookalike_groups", Set(&c->shop.lookalike_groups)},
        {"texture_dir", {[c](const json& v) { c->shop.texture_dir = v.get<std::string>(); },
                         [c] { return json(c->shop.texture_dir.string()); }}}}},
      {"scan",
       {{"speed_m_s", Set(&c->scan_path.speed_m_s)}, {"height_m", Set(&c->scan_path.height_m)},
        {"sweep_period_s", Set(&c->scan_path.sweep_period_s)}, {"passes", Set(&c->scan_path.passes)},
        {"turn_rate_deg_s", Set(&c->scan_path.turn_rate_deg_s)},
        {"rate_hz", Set(&c->scan.rate_hz)}, {"supersampling", Set(&c->scan.supersampling)}}},
      {"hd", {{"rate_hz", Set(&c->hd.rate_hz)}, {"supersampling", Set(&c->hd.supersampling)}}},
      {"depth",
       {{"min_range_m", Set(&c->depth.min_range_m)}, {"max_range_m", Set(&c->depth.max_range_m)},
        {"noise_a_m", Set(&c->depth.noise_a_m)}, {"noise_b_m", Set(&c->depth.noise_b_m)},
        {"grazing_cos_min", Set(&c->depth.grazing_cos_min)}, {"edge_dropout", Set(&c->depth.edge_dropout)}}},
      {"etg",
       {{"participants", Set(&c->etg.participants)}, {"video_fps", Set(&c->etg.video_fps)},
        {"gaze_rate_hz", Set(&c->etg.gaze_rate_hz)}, {"max_duration_s", Set(&c->etg.max_duration_s)},
        {"motion_blur", Set(&c->etg.motion_blur)}, {"exposure_variation", Set(&c->etg.exposure_variation)},
        {"sensor_noise", Set(&c->etg.sensor_noise)}, {"supersampling", Set(&c->etg.supersampling)},
        {"gaze_noise_deg", Set(&c->etg.gaze_noise_deg)}, {"gaze_bias_yaw_deg", Set(&c->etg.gaze_bias_yaw_deg)},
        {"gaze_bias_pitch_deg", Set(&c->etg.gaze_bias_pitch_deg)},
        {"imu_rate_hz", Set(&c->etg.imu.rate_hz)}, {"imu_gyro_noise_deg_s", Set(&c->etg.imu.gyro_noise_deg_s)},
        {"imu_gyro_bias_deg_s", Set(&c->etg.imu.gyro_bias_deg_s)}, {"imu_accel_noise_g", Set(&c->etg.imu.accel_noise_g)},
        {"imu_accel_bias_g", Set(&c->etg.imu.accel_bias_g)},
        {"imu_camera_pitch_down_deg", Set(&c->etg.imu.camera_pitch_down_deg)},
        {"targets", Set(&c->etg.participant.targets)}, {"dwell_s", Set(&c->etg.participant.dwell_s)},
        {"walk_speed_m_s", Set(&c->etg.participant.walk_speed_m_s)},
        {"distractors_per_target", Set(&c->etg.participant.distractors_per_target)}}},
  };
}

std::string KnownKeys(const Section& section) {
  std::vector<std::string> keys;
  for (const auto& [key, setter] : section) keys.push_back(key);
  return absl::StrJoin(keys, ", ");
}

absl::Status ApplySection(const std::string& name, const json& values, const Section& section, const std::string& source) {
  for (const auto& [key, value] : values.items()) {
    const auto it = section.find(key);
    const std::string full = name.empty() ? key : name + "." + key;
    if (it == section.end()) {
      return absl::InvalidArgumentError(absl::StrCat(source, ": unknown key '", full, "' (known: ", KnownKeys(section), ")"));
    }
    try {
      it->second.set(value);
    } catch (const json::exception& error) {
      return absl::InvalidArgumentError(absl::StrCat(source, ": key '", full, "': ", error.what()));
    }
  }
  return absl::OkStatus();
}

absl::Status PositiveRate(double value, const char* name) {
  if (!(value > 0)) return absl::InvalidArgumentError(absl::StrCat(name, " must be > 0, got ", value));
  return absl::OkStatus();
}

absl::Status ValidSupersampling(int value, const char* name) {
  if (value < 1 || value > 8) return absl::InvalidArgumentError(absl::StrCat(name, " must be in 1..8, got ", value));
  return absl::OkStatus();
}

}  // namespace

absl::Status SimConfig::Validate() const {
  A3D_RETURN_IF_ERROR(shop.Validate());
  A3D_RETURN_IF_ERROR(scan_path.Validate());
  A3D_RETURN_IF_ERROR(depth.Validate());
  A3D_RETURN_IF_ERROR(etg.participant.Validate());
  A3D_RETURN_IF_ERROR(Annotate(etg.imu.Validate(), "etg.imu_*"));
  A3D_RETURN_IF_ERROR(Annotate(scan.camera.Validate(), "scan camera"));
  A3D_RETURN_IF_ERROR(Annotate(hd.camera.Validate(), "hd camera"));
  A3D_RETURN_IF_ERROR(Annotate(etg.camera.Validate(), "etg camera"));
  A3D_RETURN_IF_ERROR(PositiveRate(scan.rate_hz, "scan.rate_hz"));
  A3D_RETURN_IF_ERROR(PositiveRate(hd.rate_hz, "hd.rate_hz"));
  A3D_RETURN_IF_ERROR(PositiveRate(etg.video_fps, "etg.video_fps"));
  A3D_RETURN_IF_ERROR(PositiveRate(etg.gaze_rate_hz, "etg.gaze_rate_hz"));
  if (etg.gaze_rate_hz > 200) return absl::InvalidArgumentError("etg.gaze_rate_hz must be <= 200");
  if (etg.participants < 0) return absl::InvalidArgumentError("etg.participants must be >= 0");
  if (etg.max_duration_s < 0) return absl::InvalidArgumentError("etg.max_duration_s must be >= 0");
  if (etg.motion_blur < 0 || etg.motion_blur > 1) return absl::InvalidArgumentError("etg.motion_blur must be in [0, 1]");
  if (etg.exposure_variation < 0 || etg.exposure_variation >= 1) return absl::InvalidArgumentError("etg.exposure_variation must be in [0, 1)");
  if (etg.sensor_noise < 0) return absl::InvalidArgumentError("etg.sensor_noise must be >= 0");
  if (!(etg.gaze_noise_deg >= 0)) return absl::InvalidArgumentError("etg.gaze_noise_deg must be >= 0");
  A3D_RETURN_IF_ERROR(ValidSupersampling(scan.supersampling, "scan.supersampling"));
  A3D_RETURN_IF_ERROR(ValidSupersampling(hd.supersampling, "hd.supersampling"));
  A3D_RETURN_IF_ERROR(ValidSupersampling(etg.supersampling, "etg.supersampling"));
  return absl::OkStatus();
}

absl::StatusOr<SimConfig> PresetConfig(const std::string& preset, uint32_t seed) {
  SimConfig config;
  config.preset = preset;
  config.seed = seed;
  config.etg.camera = EtgFisheye();
  if (preset == "small") {
    config.shop.room_length_m = 6.0;
    config.shop.room_width_m = 4.0;
    config.shop.shelf_length_m = 4.0;
    config.shop.aisles = 1;
    config.etg.participants = 1;
    config.etg.max_duration_s = 12;
    config.scan_path.speed_m_s = 0.6;
    config.hd.rate_hz = 5;
    config.etg.participant.targets = 3;
  } else if (preset == "paper") {
    config.shop.room_length_m = 20.0;
    config.shop.room_width_m = 8.0;
    config.shop.shelf_length_m = 16.0;
    config.shop.aisles = 3;
    config.shop.lookalike_groups = 4;
    config.etg.participants = 2;
    config.etg.participant.targets = 8;
    config.scan.supersampling = 2;
    config.etg.supersampling = 2;
  } else {
    return absl::InvalidArgumentError(absl::StrCat("unknown preset '", preset, "' (known: small, paper)"));
  }
  config.shop.seed = seed;
  return config;
}

absl::Status ApplyConfigJson(const json& overrides, const std::string& source, SimConfig* config) {
  if (!overrides.is_object()) return absl::InvalidArgumentError(absl::StrCat(source, ": must be a JSON object"));
  std::map<std::string, Section> sections = Sections(config);
  json top = json::object();
  for (const auto& [key, value] : overrides.items()) {
    if (sections.count(key) && key != "") {
      if (!value.is_object()) return absl::InvalidArgumentError(absl::StrCat(source, ": key '", key, "' must be an object"));
      A3D_RETURN_IF_ERROR(ApplySection(key, value, sections[key], source));
    } else {
      top[key] = value;
    }
  }
  A3D_RETURN_IF_ERROR(ApplySection("", top, sections[""], source));
  config->shop.seed = config->seed;
  return absl::OkStatus();
}

absl::Status ApplyConfigFile(const std::filesystem::path& path, SimConfig* config) {
  A3D_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path));
  const json overrides = json::parse(text, nullptr, false);
  if (overrides.is_discarded()) return absl::InvalidArgumentError(absl::StrCat(path.string(), ": not valid JSON"));
  return ApplyConfigJson(overrides, path.string(), config);
}

json ConfigToJson(const SimConfig& config) {
  SimConfig copy = config;  // Sections() binds to a mutable config; only getters are used
  json out = {{"preset", config.preset}};
  for (const auto& [name, section] : Sections(&copy)) {
    json& target = name.empty() ? out : out[name];
    for (const auto& [key, field] : section) target[key] = field.get();
  }
  return out;
}

}  // namespace a3d::sim

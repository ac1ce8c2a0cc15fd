#pragma once
// camera.json: the intrinsics of a scan folder (TUM has no intrinsics file, so we define
// one), optionally with a second, rigidly mounted HD colour camera. Schema in
// docs/formats_scan.md. Errors name the file, the line of the key and the key:
//   camera.json:4: 'fx': expected a number, found string "525"

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json_fwd.hpp>

#include "absl/status/statusor.h"
#include "core/camera/camera.h"
#include "core/geometry/rigid3.h"
#include "core/scan/scan.h"

namespace a3d {

inline constexpr std::string_view kCameraJsonName = "camera.json";

struct HdCameraConfig {
  Camera camera;
  Rigid3d rgb_from_hd;
  std::string image_list = "hd_rgb.txt";  // relative to the scan folder
};

struct ScanCameraConfig {
  Camera camera;
  std::optional<double> depth_scale;  // units per metre; the layout's default when absent
  std::optional<HdCameraConfig> hd;
};

// The common Kinect v1 default (640x480, f=525, centre 319.5/239.5), used by TUM tools and
// Open3D's PrimeSense default when no calibration is given.
Camera KinectDefaultCamera();
// ICL-NUIM's published intrinsics (fy is negative: its renderer's y axis points up).
Camera IclNuimDefaultCamera();

absl::StatusOr<ScanCameraConfig> ParseCameraJson(std::string_view content,
                                                 std::string_view source_name);
absl::StatusOr<ScanCameraConfig> ReadCameraJson(const std::filesystem::path& path);
// Pretty-printed JSON; numbers are written losslessly.
std::string FormatCameraJson(const ScanCameraConfig& config);
// The intrinsics keys of camera.json (width ... distortion), in schema order.
nlohmann::ordered_json CameraToJson(const Camera& camera);

// What a layout assumes when its folder has no camera.json.
struct IntrinsicsDefaults {
  Camera camera;
  double depth_scale = 5000.0;
  std::string
      name;  // recorded as RgbdScan::intrinsics_source, e.g. "Kinect default: 640x480, f=525"
};

// Fills scan->camera, depth_scale, intrinsics_source/defaulted and hd (reading the HD image
// list) from `dir`/camera.json when it exists, else from `defaults`.
absl::Status LoadScanCamera(const std::filesystem::path& dir, const IntrinsicsDefaults& defaults,
                            RgbdScan* scan);

}  // namespace a3d

#pragma once
// RGB-D frames from an OpenNI2 device (ASUS Xtion, PrimeSense Carmine; Kinect v1 with
// libfreenect's OpenNI2 driver) or an .oni recording, which OpenNI2 opens as a device.
// Depth is encoded as a 16-bit PNG (lossless, in the device's units: 1 mm or 100 µm, given
// as depth_scale in camera.json), colour as JPEG or PNG. Depth is registered to colour
// when the device supports it, so one camera.json describes both; its intrinsics come from
// the colour stream's field of view (OpenNI2 reports no calibration).
//
// OpenNI2 is initialised once per process and never shut down: its drivers' threads may
// outlive OpenNI::shutdown (the DummyDevice driver crashes then); the OS frees it at exit.

#include <chrono>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "client/capture/capture_source.h"

namespace a3d::client {

enum class ColourEncoding { kJpeg, kPng };

struct OpenNiSourceOptions {
  std::string device_uri;            // empty: the first device OpenNI2 lists
  std::filesystem::path oni_file;    // set: play back this .oni recording instead
  ColourEncoding colour_encoding = ColourEncoding::kJpeg;
  int jpeg_quality = 95;
  int64_t max_frames = 0;            // colour frames; 0: until stopped or the end of the file
  double max_duration_s = 0;         // device time; 0: no limit
  std::chrono::milliseconds frame_timeout{3000};  // no frame for this long: an error
  std::function<bool()> should_stop;  // polled between frames (e.g. set by Ctrl-C)

  absl::Status Validate() const;
};

struct OpenNiDeviceInfo {
  std::string uri;
  std::string vendor;
  std::string name;
  int usb_vendor_id = 0;
  int usb_product_id = 0;
};

// The devices OpenNI2 lists now (possibly none).
absl::StatusOr<std::vector<OpenNiDeviceInfo>> ListOpenNiDevices();

// Where OpenNI2 loads its drivers from and which it finds there, for messages:
// "drivers folder /usr/lib/x86_64-linux-gnu/OpenNI2/Drivers (...): libOniFile.so, libPS1080.so".
std::string DescribeOpenNiDrivers();

// Opens the device (or file) and its depth and colour streams. No device: NotFound naming
// what was looked for (the empty device list and the drivers folder).
absl::StatusOr<std::unique_ptr<CaptureSource>> OpenOpenNiSource(const OpenNiSourceOptions& options);

}  // namespace a3d::client

#pragma once
// An RGB-D scan: timestamped colour and depth images (registered, same intrinsics), an
// optional ground-truth or estimated trajectory, and an optional rigidly mounted HD colour
// camera. Paths are relative to `root`. See docs/formats.md for the TUM-based layout.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/camera/camera.h"
#include "core/geometry/rigid3.h"

namespace a3d {

struct TimedFile {
  int64_t timestamp_ns = 0;
  std::string path;  // relative to RgbdScan::root
};

struct TimedPose {
  int64_t timestamp_ns = 0;
  Rigid3d world_from_camera;
};

// A colour image paired with the depth image closest in time.
struct RgbdFrame {
  int64_t timestamp_ns = 0;  // of the colour image
  std::string rgb_path;
  std::string depth_path;
  int64_t depth_offset_ns = 0;  // depth timestamp - colour timestamp
};

struct HdColourStream {
  Camera camera;
  Rigid3d rgb_from_hd;  // maps points in the HD camera frame into the RGB-D colour frame
  std::vector<TimedFile> images;
};

struct RgbdScan {
  std::filesystem::path root;
  std::string layout;          // "tum", "image_folders"
  Camera camera;               // of colour and depth (registered)
  double depth_scale = 5000.0; // depth image units per metre (TUM: 5000, mm PNG: 1000)
  std::vector<TimedFile> rgb;
  std::vector<TimedFile> depth;
  std::vector<RgbdFrame> frames;        // associated pairs
  std::vector<TimedPose> trajectory;    // world_from_camera; empty when unknown
  std::string trajectory_source;        // "groundtruth.txt", "trajectory.log", ...
  std::optional<HdColourStream> hd;
};

}  // namespace a3d

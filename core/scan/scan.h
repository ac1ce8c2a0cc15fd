#pragma once
// An RGB-D scan: timestamped colour and depth images (registered, same intrinsics), an
// optional ground-truth or estimated trajectory, and an optional rigidly mounted HD colour
// camera. Image paths are relative to `root`. The on-disk layouts are described in
// docs/formats_scan.md; readers are in scan_reader.h, tum_format.h and image_folders.h.
//
// Units and frames: timestamps are int64 nanoseconds; poses are world_from_camera in metres;
// camera axes are OpenCV's (x right, y down, z forward).

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/camera/camera.h"
#include "core/geometry/rigid3.h"

namespace a3d {

enum class ScanLayout {
  kTum,           // rgb.txt + depth.txt (+ groundtruth.txt, camera.json)
  kImageFolders,  // image/ or color/ + depth/, frames paired by file stem
};

// "tum", "image_folders".
std::string_view ScanLayoutName(ScanLayout layout);

struct TimedFile {
  int64_t timestamp_ns = 0;
  std::string path;  // relative to RgbdScan::root
};

struct TimedPose {
  int64_t timestamp_ns = 0;
  Rigid3d world_from_camera;
};

// A colour image paired with the depth image closest in time (see association.h).
struct RgbdFrame {
  int64_t timestamp_ns = 0;  // of the colour image
  int rgb_index = 0;         // into RgbdScan::rgb
  int depth_index = 0;       // into RgbdScan::depth
  std::string rgb_path;
  std::string depth_path;
  int64_t depth_offset_ns = 0;  // depth timestamp - colour timestamp
};

struct HdColourStream {
  Camera camera;
  Rigid3d rgb_from_hd;  // maps points in the HD camera frame into the RGB-D colour frame
  std::string image_list = "hd_rgb.txt";  // relative to root, same line format as rgb.txt
  std::vector<TimedFile> images;
};

// How many listed image files exist on disk, per stream.
struct ImageFileCount {
  int64_t listed = 0;
  int64_t present = 0;
  std::string first_missing;  // relative path of the first missing file; empty when none
};

// Filled by ReadScan when ScanReadOptions::check_image_files is set. Lists without images
// (e.g. the TUM fr1/xyz sample ships only the .txt files) are legal when
// ScanReadOptions::require_image_files is false; the counts then say what is missing.
struct ImageFileCheck {
  bool checked = false;
  ImageFileCount rgb;
  ImageFileCount depth;
  ImageFileCount hd;  // zero when there is no HD stream
};

struct RgbdScan {
  std::filesystem::path root;
  ScanLayout layout = ScanLayout::kTum;
  Camera camera;                // of colour and depth (registered)
  double depth_scale = 5000.0;  // depth image units per metre (TUM: 5000, mm PNG: 1000)
  // Where the intrinsics came from: "camera.json" or the name of the default used. When
  // defaulted, tools should warn: the numbers are a guess, not a calibration.
  std::string intrinsics_source;
  bool intrinsics_defaulted = false;
  // True when the layout has no timestamps and they were made up at a nominal rate.
  bool timestamps_synthesized = false;
  int64_t max_association_difference_ns = 0;  // used to build `frames`
  std::vector<TimedFile> rgb;
  std::vector<TimedFile> depth;
  std::vector<RgbdFrame> frames;      // associated pairs, in colour order
  std::vector<TimedPose> trajectory;  // world_from_camera; empty when unknown
  std::string trajectory_source;      // "groundtruth.txt", "trajectory.log", ...; empty when none
  std::optional<HdColourStream> hd;
  ImageFileCheck image_files;
};

}  // namespace a3d

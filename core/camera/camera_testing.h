#pragma once
// Test helper: the a3d-sim eye-tracking-glasses scene camera (core/sim/sim_config.cc,
// EtgFisheye): 1280x960, OpenCV fisheye, about 100 deg across. For tests below core/sim that
// need the glasses' wide-angle model (PnP, gaze rays).

#include "core/camera/camera.h"

namespace a3d::testing {

inline Camera SimSceneFisheye() {
  Camera camera = Camera::Pinhole(1280, 960, 560, 560, 639.5, 479.5);
  camera.model = CameraModelType::kOpenCvFisheye;
  camera.distortion = {0.03, -0.01, 0.002, -0.0005};
  return camera;
}

}  // namespace a3d::testing

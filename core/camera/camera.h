#pragma once
// Camera models: pinhole, OpenCV radial-tangential (k1 k2 p1 p2 [k3 [k4 k5 k6]], the
// rational model), and OpenCV fisheye / Kannala-Brandt (k1 k2 k3 k4), because eye-tracker
// scene cameras are wide. Conventions follow OpenCV: x right, y down, z forward; pixel (0,0)
// is the centre of the top-left pixel. Pure Eigen, so the server and tests need no OpenCV.

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"

namespace a3d {

enum class CameraModelType { kPinhole, kOpenCvRadTan, kOpenCvFisheye };

// "pinhole", "opencv", "opencv_fisheye".
std::string_view CameraModelName(CameraModelType type);
absl::StatusOr<CameraModelType> ParseCameraModelName(std::string_view name);

struct Camera {
  CameraModelType model = CameraModelType::kPinhole;
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  // kPinhole: empty. kOpenCvRadTan: 4, 5 or 8 coefficients (OpenCV order). kOpenCvFisheye: 4.
  std::vector<double> distortion;

  static Camera Pinhole(int width, int height, double fx, double fy, double cx, double cy);

  // Checks sizes, focal lengths (non-zero; ICL's negative fy is allowed), coefficient count.
  absl::Status Validate() const;

  // Pixel of a point in the camera frame; nullopt when it cannot be imaged (behind the
  // camera for pinhole/radtan, beyond 180 degrees for fisheye). May lie outside the image.
  std::optional<Eigen::Vector2d> Project(const Eigen::Vector3d& p_camera) const;

  // Unit-length viewing ray in the camera frame for a pixel; nullopt when the undistortion
  // does not converge (pixel far outside the calibrated field of view).
  std::optional<Eigen::Vector3d> PixelToRay(const Eigen::Vector2d& pixel) const;

  // The 3D point at `depth` along the optical axis (z = depth) that images at `pixel`.
  std::optional<Eigen::Vector3d> Unproject(const Eigen::Vector2d& pixel, double depth) const;

  bool IsInImage(const Eigen::Vector2d& pixel) const;

  // The same camera for an image resized to new_width x new_height.
  Camera Scaled(int new_width, int new_height) const;

  // Distortion applied to normalized coordinates (x/z, y/z); radtan and pinhole only.
  Eigen::Vector2d DistortNormalized(const Eigen::Vector2d& undistorted) const;
};

}  // namespace a3d

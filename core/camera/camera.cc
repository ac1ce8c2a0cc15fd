#include "core/camera/camera.h"

#include <cmath>

#include <Eigen/Dense>

#include "absl/strings/str_cat.h"
#include "core/util/status.h"

namespace a3d {
namespace {

constexpr int kMaxUndistortIterations = 30;
constexpr double kUndistortTolerance = 1e-12;

// Kannala-Brandt: theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8).
double FisheyeDistortTheta(const std::vector<double>& k, double theta) {
  const double t2 = theta * theta;
  return theta * (1 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3]))));
}

double FisheyeDistortThetaDerivative(const std::vector<double>& k, double theta) {
  const double t2 = theta * theta;
  return 1 + t2 * (3 * k[0] + t2 * (5 * k[1] + t2 * (7 * k[2] + t2 * 9 * k[3])));
}

// Inverts theta_d -> theta by Newton's method; nullopt when it does not converge or the
// distortion curve folds over (derivative <= 0), where pixels have no unique ray.
std::optional<double> FisheyeUndistortTheta(const std::vector<double>& k, double theta_d) {
  double theta = theta_d;
  for (int i = 0; i < kMaxUndistortIterations; ++i) {
    const double derivative = FisheyeDistortThetaDerivative(k, theta);
    if (derivative <= 0) return std::nullopt;
    const double step = (FisheyeDistortTheta(k, theta) - theta_d) / derivative;
    theta -= step;
    if (std::abs(step) < kUndistortTolerance) break;
  }
  if (!(theta >= 0 && theta < M_PI) ||
      std::abs(FisheyeDistortTheta(k, theta) - theta_d) > 1e-9) {
    return std::nullopt;
  }
  return theta;
}

// Forward-difference Jacobian of DistortNormalized at `p`.
Eigen::Matrix2d DistortionJacobian(const Camera& camera, const Eigen::Vector2d& p) {
  constexpr double kStep = 1e-7;
  const Eigen::Vector2d at_p = camera.DistortNormalized(p);
  Eigen::Matrix2d jacobian;
  for (int axis = 0; axis < 2; ++axis) {
    Eigen::Vector2d shifted = p;
    shifted[axis] += kStep;
    jacobian.col(axis) = (camera.DistortNormalized(shifted) - at_p) / kStep;
  }
  return jacobian;
}

// Inverts DistortNormalized by Gauss-Newton with a numeric Jacobian and step halving, robust
// for the strong rational (8-coefficient) models that wide scene cameras use, where the
// plain fixed-point iteration OpenCV uses diverges near the image corners.
std::optional<Eigen::Vector2d> UndistortNormalized(const Camera& camera,
                                                   const Eigen::Vector2d& distorted) {
  Eigen::Vector2d estimate = distorted;
  Eigen::Vector2d residual = camera.DistortNormalized(estimate) - distorted;
  for (int i = 0; i < 4 * kMaxUndistortIterations; ++i) {
    if (residual.norm() < kUndistortTolerance) return estimate;
    const Eigen::Matrix2d jacobian = DistortionJacobian(camera, estimate);
    if (std::abs(jacobian.determinant()) < 1e-12) return std::nullopt;
    const Eigen::Vector2d step = jacobian.inverse() * residual;
    double scale = 1.0;
    for (; scale > 1e-4; scale *= 0.5) {
      const Eigen::Vector2d candidate = estimate - scale * step;
      const Eigen::Vector2d candidate_residual = camera.DistortNormalized(candidate) - distorted;
      if (candidate.allFinite() && candidate_residual.norm() < residual.norm()) {
        estimate = candidate;
        residual = candidate_residual;
        break;
      }
    }
    if (scale <= 1e-4) break;  // no descent direction left
  }
  if (residual.norm() > 1e-8) return std::nullopt;
  // A solution where the distortion map reverses orientation lies past the fold of the
  // radial curve: a spurious second ray, not the one the lens images.
  if (DistortionJacobian(camera, estimate).determinant() <= 0) return std::nullopt;
  return estimate;
}

}  // namespace

std::string_view CameraModelName(CameraModelType type) {
  switch (type) {
    case CameraModelType::kPinhole: return "pinhole";
    case CameraModelType::kOpenCvRadTan: return "opencv";
    case CameraModelType::kOpenCvFisheye: return "opencv_fisheye";
  }
  return "unknown";
}

absl::StatusOr<CameraModelType> ParseCameraModelName(std::string_view name) {
  if (name == "pinhole") return CameraModelType::kPinhole;
  if (name == "opencv") return CameraModelType::kOpenCvRadTan;
  if (name == "opencv_fisheye") return CameraModelType::kOpenCvFisheye;
  return absl::InvalidArgumentError(absl::StrCat(
      "unknown camera model '", ToAbsl(name), "' (expected pinhole, opencv or opencv_fisheye)"));
}

Camera Camera::Pinhole(int width, int height, double fx, double fy, double cx, double cy) {
  Camera camera;
  camera.width = width;
  camera.height = height;
  camera.fx = fx;
  camera.fy = fy;
  camera.cx = cx;
  camera.cy = cy;
  return camera;
}

absl::Status Camera::Validate() const {
  if (width <= 0 || height <= 0) {
    return absl::InvalidArgumentError(absl::StrCat("camera size ", width, "x", height, " is not positive"));
  }
  if (!std::isfinite(fx) || !std::isfinite(fy) || fx == 0 || fy == 0) {
    return absl::InvalidArgumentError(absl::StrCat("camera focal lengths fx=", fx, " fy=", fy, " must be finite and non-zero"));
  }
  if (!std::isfinite(cx) || !std::isfinite(cy)) {
    return absl::InvalidArgumentError("camera principal point is not finite");
  }
  for (double k : distortion) {
    if (!std::isfinite(k)) return absl::InvalidArgumentError("camera distortion coefficient is not finite");
  }
  const size_t n = distortion.size();
  switch (model) {
    case CameraModelType::kPinhole:
      if (n != 0) return absl::InvalidArgumentError(absl::StrCat("pinhole camera takes no distortion, got ", n, " coefficients"));
      break;
    case CameraModelType::kOpenCvRadTan:
      if (n != 4 && n != 5 && n != 8) {
        return absl::InvalidArgumentError(absl::StrCat("opencv camera takes 4, 5 or 8 distortion coefficients (k1 k2 p1 p2 [k3 [k4 k5 k6]]), got ", n));
      }
      break;
    case CameraModelType::kOpenCvFisheye:
      if (n != 4) return absl::InvalidArgumentError(absl::StrCat("opencv_fisheye camera takes 4 distortion coefficients (k1..k4), got ", n));
      break;
  }
  return absl::OkStatus();
}

Eigen::Vector2d Camera::DistortNormalized(const Eigen::Vector2d& p) const {
  if (model != CameraModelType::kOpenCvRadTan) return p;
  const std::vector<double>& d = distortion;
  const double k1 = d[0], k2 = d[1], p1 = d[2], p2 = d[3];
  const double k3 = d.size() > 4 ? d[4] : 0.0;
  const double k4 = d.size() > 5 ? d[5] : 0.0, k5 = d.size() > 5 ? d[6] : 0.0,
               k6 = d.size() > 5 ? d[7] : 0.0;
  const double x = p.x(), y = p.y();
  const double r2 = x * x + y * y, r4 = r2 * r2, r6 = r4 * r2;
  const double radial = (1 + k1 * r2 + k2 * r4 + k3 * r6) / (1 + k4 * r2 + k5 * r4 + k6 * r6);
  return {x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
          y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y};
}

std::optional<Eigen::Vector2d> Camera::Project(const Eigen::Vector3d& p_camera) const {
  Eigen::Vector2d distorted;
  if (model == CameraModelType::kOpenCvFisheye) {
    const double r = p_camera.head<2>().norm();
    const double theta = std::atan2(r, p_camera.z());
    if (theta >= M_PI - 1e-9) return std::nullopt;
    if (r < 1e-15) {
      if (p_camera.z() <= 0) return std::nullopt;
      distorted = Eigen::Vector2d::Zero();
    } else {
      distorted = p_camera.head<2>() * (FisheyeDistortTheta(distortion, theta) / r);
    }
  } else {
    if (p_camera.z() <= 0) return std::nullopt;
    distorted = DistortNormalized(p_camera.head<2>() / p_camera.z());
  }
  return Eigen::Vector2d(fx * distorted.x() + cx, fy * distorted.y() + cy);
}

std::optional<Eigen::Vector3d> Camera::PixelToRay(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d distorted((pixel.x() - cx) / fx, (pixel.y() - cy) / fy);
  if (model == CameraModelType::kOpenCvFisheye) {
    const double theta_d = distorted.norm();
    if (theta_d < 1e-15) return Eigen::Vector3d::UnitZ();
    const std::optional<double> theta = FisheyeUndistortTheta(distortion, theta_d);
    if (!theta) return std::nullopt;
    const Eigen::Vector2d direction_xy = distorted / theta_d;
    return Eigen::Vector3d(std::sin(*theta) * direction_xy.x(),
                           std::sin(*theta) * direction_xy.y(), std::cos(*theta));
  }
  const std::optional<Eigen::Vector2d> normalized =
      model == CameraModelType::kPinhole ? std::optional(distorted)
                                         : UndistortNormalized(*this, distorted);
  if (!normalized) return std::nullopt;
  return Eigen::Vector3d(normalized->x(), normalized->y(), 1.0).normalized();
}

std::optional<Eigen::Vector3d> Camera::Unproject(const Eigen::Vector2d& pixel, double depth) const {
  const std::optional<Eigen::Vector3d> ray = PixelToRay(pixel);
  if (!ray || ray->z() <= 1e-12) return std::nullopt;
  return *ray * (depth / ray->z());
}

bool Camera::IsInImage(const Eigen::Vector2d& pixel) const {
  return pixel.x() >= -0.5 && pixel.y() >= -0.5 && pixel.x() < width - 0.5 &&
         pixel.y() < height - 0.5;
}

Camera Camera::Scaled(int new_width, int new_height) const {
  Camera scaled = *this;
  const double sx = static_cast<double>(new_width) / width;
  const double sy = static_cast<double>(new_height) / height;
  scaled.width = new_width;
  scaled.height = new_height;
  scaled.fx = fx * sx;
  scaled.fy = fy * sy;
  // Pixel centres: (c + 0.5) scales, then shift back by half a new pixel.
  scaled.cx = (cx + 0.5) * sx - 0.5;
  scaled.cy = (cy + 0.5) * sy - 0.5;
  return scaled;
}

}  // namespace a3d

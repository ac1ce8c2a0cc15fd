#include "core/localization/inertial_fill.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>

#include <Eigen/Dense>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/util/status.h"

namespace a3d::localization {
namespace {

constexpr double kDegPerRad = 180.0 / M_PI;
constexpr double kStandardGravityMS2 = 9.80665;
constexpr int kMinRotationWindows = 20;
constexpr int kMinAccelWindows = 20;
// A calibration window may span at most this many times its nominal length in time (a pause
// in the video would otherwise pair a long interval with a short one).
constexpr double kMaxWindowStretch = 1.5;
// Outliers of the calibration fits: residuals beyond this many times the median.
constexpr double kOutlierFactor = 3.0;
// The accelerometer bias is drawn toward 0 with this weight (rows in m/s^2): where the head
// never tilted, bias and gravity cannot be told apart and the bias stays near 0.
constexpr double kAccelBiasPriorWeight = 0.1;

double Seconds(int64_t ns) { return 1e-9 * static_cast<double>(ns); }

// Calibration and anchors use what vision localized, never a frame this fill made.
bool IsVisionPose(const FrameLocalization& frame) { return frame.status != FrameStatus::kLost && !frame.inertial; }

// Rotations by slerp between samples (ascending times).
class OrientationTrack {
 public:
  void Add(int64_t t_ns, const Eigen::Quaterniond& q) { samples_.push_back({t_ns, q}); }
  Eigen::Quaterniond At(int64_t t_ns) const {
    auto after = std::lower_bound(samples_.begin(), samples_.end(), t_ns,
                                  [](const Sample& s, int64_t t) { return s.t_ns < t; });
    if (after == samples_.begin()) return samples_.front().q;
    if (after == samples_.end()) return samples_.back().q;
    const Sample& before = *(after - 1);
    const double s = Seconds(t_ns - before.t_ns) / Seconds(after->t_ns - before.t_ns);
    return before.q.slerp(s, after->q);
  }

 private:
  struct Sample {
    int64_t t_ns;
    Eigen::Quaterniond q;
  };
  std::vector<Sample> samples_;
};

// Index of the first sample at or after t: the sample whose interval (previous, this] holds t.
size_t CoveringSample(const std::vector<ImuSample>& imu, int64_t t_ns) {
  return std::lower_bound(imu.begin(), imu.end(), t_ns,
                          [](const ImuSample& s, int64_t t) { return s.timestamp_ns < t; }) -
         imu.begin();
}

// True when the samples cover [t0, t1] with no interval longer than max_interval_s.
bool ImuCovers(const std::vector<ImuSample>& imu, int64_t t0_ns, int64_t t1_ns, double max_interval_s) {
  if (imu.size() < 2 || imu.front().timestamp_ns > t0_ns || imu.back().timestamp_ns < t1_ns) return false;
  for (size_t j = std::max<size_t>(CoveringSample(imu, t0_ns), 1); j < imu.size(); ++j) {
    if (Seconds(imu[j].timestamp_ns - imu[j - 1].timestamp_ns) > max_interval_s) return false;
    if (imu[j - 1].timestamp_ns >= t1_ns) break;
  }
  return true;
}

// Mean angular velocity (IMU axes) over (t0, t1]; the samples cover the interval.
Eigen::Vector3d MeanGyro(const std::vector<ImuSample>& imu, int64_t t0_ns, int64_t t1_ns) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (size_t j = std::max<size_t>(CoveringSample(imu, t0_ns), 1); j < imu.size(); ++j) {
    const int64_t begin = std::max(imu[j - 1].timestamp_ns, t0_ns);
    const int64_t end = std::min(imu[j].timestamp_ns, t1_ns);
    if (end > begin) sum += imu[j].gyro_rad_s * Seconds(end - begin);
    if (imu[j].timestamp_ns >= t1_ns) break;
  }
  return sum / Seconds(t1_ns - t0_ns);
}

// Specific force at t, linear between samples.
Eigen::Vector3d AccelAt(const std::vector<ImuSample>& imu, int64_t t_ns) {
  const size_t j = CoveringSample(imu, t_ns);
  if (j == 0) return imu.front().accel_m_s2;
  if (j >= imu.size()) return imu.back().accel_m_s2;
  const double s = Seconds(t_ns - imu[j - 1].timestamp_ns) / Seconds(imu[j].timestamp_ns - imu[j - 1].timestamp_ns);
  return (1 - s) * imu[j - 1].accel_m_s2 + s * imu[j].accel_m_s2;
}

// Times from t_start through the last query: the queries and the IMU sample times between.
std::vector<int64_t> IntegrationGrid(const std::vector<ImuSample>& imu, int64_t t_start_ns,
                                     const std::vector<int64_t>& queries_ns) {
  std::vector<int64_t> grid = queries_ns;
  grid.push_back(t_start_ns);
  const int64_t t_end = *std::max_element(grid.begin(), grid.end());
  for (size_t j = CoveringSample(imu, t_start_ns); j < imu.size() && imu[j].timestamp_ns < t_end; ++j) {
    grid.push_back(imu[j].timestamp_ns);
  }
  std::sort(grid.begin(), grid.end());
  grid.erase(std::unique(grid.begin(), grid.end()), grid.end());
  return grid;
}

// The double integrals from t_start, at each query (ascending, >= t_start), of the world
// acceleration that the accelerometer reads (rotated by orientation(t) * camera_from_imu,
// after subtracting accel_bias; gravity not added) and of the rotation that multiplies the
// bias (for the bias's least squares). Midpoint rule between grid points.
struct DoubleIntegrals {
  std::vector<Eigen::Vector3d> force;
  std::vector<Eigen::Matrix3d> rotation;
};

template <typename OrientationFn>
DoubleIntegrals IntegrateTwice(const std::vector<ImuSample>& imu, const Eigen::Quaterniond& camera_from_imu,
                               const Eigen::Vector3d& accel_bias, int64_t t_start_ns,
                               const std::vector<int64_t>& queries_ns, const OrientationFn& orientation) {
  const std::vector<int64_t> grid = IntegrationGrid(imu, t_start_ns, queries_ns);
  DoubleIntegrals out;
  out.force.reserve(queries_ns.size());
  out.rotation.reserve(queries_ns.size());
  Eigen::Vector3d position = Eigen::Vector3d::Zero(), velocity = Eigen::Vector3d::Zero();
  Eigen::Matrix3d position_m = Eigen::Matrix3d::Zero(), velocity_m = Eigen::Matrix3d::Zero();
  size_t next_query = 0;
  auto emit = [&](int64_t t_ns) {
    while (next_query < queries_ns.size() && queries_ns[next_query] == t_ns) {
      out.force.push_back(position);
      out.rotation.push_back(position_m);
      ++next_query;
    }
  };
  emit(grid.front());
  for (size_t g = 1; g < grid.size(); ++g) {
    const double dt = Seconds(grid[g] - grid[g - 1]);
    const int64_t mid_ns = grid[g - 1] + (grid[g] - grid[g - 1]) / 2;
    const Eigen::Matrix3d world_from_imu = (orientation(mid_ns) * camera_from_imu).toRotationMatrix();
    const Eigen::Vector3d accel = world_from_imu * (AccelAt(imu, mid_ns) - accel_bias);
    position += velocity * dt + 0.5 * accel * dt * dt;
    velocity += accel * dt;
    position_m += velocity_m * dt + 0.5 * world_from_imu * dt * dt;
    velocity_m += world_from_imu * dt;
    emit(grid[g]);
  }
  return out;
}

double MedianFrameIntervalS(const std::vector<FrameLocalization>& frames) {
  std::vector<int64_t> intervals;
  for (size_t i = 1; i < frames.size(); ++i) intervals.push_back(frames[i].timestamp_ns - frames[i - 1].timestamp_ns);
  if (intervals.empty()) return 0;
  std::nth_element(intervals.begin(), intervals.begin() + intervals.size() / 2, intervals.end());
  return Seconds(intervals[intervals.size() / 2]);
}

// True when frames [first, last] are all localized.
bool AllLocalized(const std::vector<FrameLocalization>& frames, size_t first, size_t last) {
  for (size_t i = first; i <= last; ++i) {
    if (!IsVisionPose(frames[i])) return false;
  }
  return true;
}

double Median(std::vector<double> values) {
  if (values.empty()) return 0;
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

double Rms(const std::vector<double>& values) {
  double sum_squares = 0;
  for (double v : values) sum_squares += v * v;
  return values.empty() ? 0 : std::sqrt(sum_squares / values.size());
}

// `fit` on all items, then again without those whose residual (Fit::residuals, one per item)
// is beyond kOutlierFactor times the median, unless fewer than min_items would remain.
template <typename Item, typename FitFn>
auto FitWithoutOutliers(const std::vector<Item>& items, int min_items, FitFn fit) {
  auto result = fit(items);
  const double cutoff = kOutlierFactor * Median(result.residuals);
  std::vector<Item> inliers;
  for (size_t i = 0; i < items.size(); ++i) {
    if (result.residuals[i] <= cutoff) inliers.push_back(items[i]);
  }
  if (static_cast<int>(inliers.size()) >= min_items) result = fit(inliers);
  return result;
}

// ---------------------------------------------------------------- rotation calibration
struct RatePair {
  Eigen::Vector3d gyro;    // IMU axes, rad/s
  Eigen::Vector3d vision;  // camera axes, rad/s
};

struct RotationFit {
  Eigen::Quaterniond camera_from_imu;
  Eigen::Vector3d gyro_bias;
  std::vector<double> residuals;  // rad/s, per pair
};

// vision = R (gyro - bias): Kabsch on the centred clouds, then the bias from the means.
RotationFit FitRotation(const std::vector<RatePair>& pairs) {
  Eigen::Vector3d gyro_mean = Eigen::Vector3d::Zero(), vision_mean = Eigen::Vector3d::Zero();
  for (const RatePair& p : pairs) {
    gyro_mean += p.gyro;
    vision_mean += p.vision;
  }
  gyro_mean /= pairs.size();
  vision_mean /= pairs.size();
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const RatePair& p : pairs) covariance += (p.gyro - gyro_mean) * (p.vision - vision_mean).transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(covariance, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1 : 1;
  const Eigen::Matrix3d rotation = svd.matrixV() * d * svd.matrixU().transpose();
  RotationFit fit;
  fit.camera_from_imu = Eigen::Quaterniond(rotation).normalized();
  fit.gyro_bias = gyro_mean - rotation.transpose() * vision_mean;
  for (const RatePair& p : pairs) fit.residuals.push_back((p.vision - rotation * (p.gyro - fit.gyro_bias)).norm());
  return fit;
}

double SecondLargestSpread(const std::vector<RatePair>& pairs) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const RatePair& p : pairs) mean += p.gyro;
  mean /= pairs.size();
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const RatePair& p : pairs) covariance += (p.gyro - mean) * (p.gyro - mean).transpose();
  covariance /= pairs.size();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(covariance);
  return std::sqrt(std::max(0.0, eigen.eigenvalues()[1]));  // ascending: [1] is the middle one
}

std::vector<RatePair> RatePairs(const std::vector<FrameLocalization>& frames, const std::vector<ImuSample>& imu,
                                const InertialFillOptions& options, double frame_interval_s) {
  std::vector<RatePair> pairs;
  const size_t w = std::max(1, options.rotation_window_frames);
  for (size_t k = 0; k + w < frames.size(); ++k) {
    if (!AllLocalized(frames, k, k + w)) continue;
    const int64_t t0 = frames[k].timestamp_ns, t1 = frames[k + w].timestamp_ns;
    if (Seconds(t1 - t0) > kMaxWindowStretch * w * frame_interval_s) continue;
    if (!ImuCovers(imu, t0, t1, options.max_imu_interval_s)) continue;
    const Eigen::Quaterniond relative =
        frames[k].world_from_camera.rotation.inverse() * frames[k + w].world_from_camera.rotation;
    pairs.push_back({MeanGyro(imu, t0, t1), RotationVector(relative) / Seconds(t1 - t0)});
  }
  return pairs;
}

absl::Status CalibrateRotation(const std::vector<FrameLocalization>& frames, const std::vector<ImuSample>& imu,
                               const InertialFillOptions& options, double frame_interval_s, ImuCalibration* out) {
  std::vector<RatePair> pairs = RatePairs(frames, imu, options, frame_interval_s);
  if (static_cast<int>(pairs.size()) < kMinRotationWindows) {
    return absl::FailedPreconditionError(absl::StrCat(
        "too few localized frames overlap the IMU stream to calibrate it (", pairs.size(), " windows of ",
        options.rotation_window_frames, " frames, ", kMinRotationWindows, " needed)"));
  }
  out->rotation_excitation_deg_s = kDegPerRad * SecondLargestSpread(pairs);
  if (out->rotation_excitation_deg_s < options.min_rotation_excitation_deg_s) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "the head hardly turned while localized (angular velocities spread %.1f deg/s about their second axis, "
        "%.1f needed): the IMU's rotation to the scene camera cannot be determined",
        out->rotation_excitation_deg_s, options.min_rotation_excitation_deg_s));
  }
  const RotationFit fit = FitWithoutOutliers(pairs, kMinRotationWindows, FitRotation);
  out->camera_from_imu = fit.camera_from_imu;
  out->gyro_bias_rad_s = fit.gyro_bias;
  out->rotation_windows = static_cast<int>(fit.residuals.size());
  out->rotation_residual_deg_s = kDegPerRad * Rms(fit.residuals);
  if (out->rotation_residual_deg_s > options.max_rotation_residual_deg_s) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "the gyroscope does not follow the localized frames (RMS difference %.1f deg/s after the fit, at most %.1f): "
        "is the IMU stream of this recording, on the video's clock?",
        out->rotation_residual_deg_s, options.max_rotation_residual_deg_s));
  }
  return absl::OkStatus();
}

// ---------------------------------------------------------------- gravity and accel bias
// One window: the second difference of the localized positions at (first, middle, last)
// against that of the accelerometer's double integral. Rows of A x = b with
// x = (gravity_world, accel_bias), in m/s^2.
struct AccelRows {
  Eigen::Matrix<double, 3, 6> a;
  Eigen::Vector3d b;
};

AccelRows AccelWindow(const std::vector<FrameLocalization>& frames, const std::vector<ImuSample>& imu,
                                     const Eigen::Quaterniond& camera_from_imu, size_t first, size_t middle,
                                     size_t last) {
  OrientationTrack vision;
  for (size_t i = first; i <= last; ++i) vision.Add(frames[i].timestamp_ns, frames[i].world_from_camera.rotation);
  const int64_t t0 = frames[first].timestamp_ns;
  const DoubleIntegrals integrals =
      IntegrateTwice(imu, camera_from_imu, Eigen::Vector3d::Zero(), t0,
                     {frames[middle].timestamp_ns, frames[last].timestamp_ns},
                     [&](int64_t t) { return vision.At(t); });
  const double tau1 = Seconds(frames[middle].timestamp_ns - t0), tau2 = Seconds(frames[last].timestamp_ns - t0);
  // D[x] = (x(tau2) - x(0)) / tau2 - (x(tau1) - x(0)) / tau1 removes position and velocity;
  // D[tau^2 / 2] = (tau2 - tau1) / 2. Rows divided by it, so they read as accelerations.
  const double scale = 0.5 * (tau2 - tau1);
  const Eigen::Vector3d& p0 = frames[first].world_from_camera.translation;
  const Eigen::Vector3d d_position = (frames[last].world_from_camera.translation - p0) / tau2 -
                                     (frames[middle].world_from_camera.translation - p0) / tau1;
  const Eigen::Vector3d d_force = integrals.force[1] / tau2 - integrals.force[0] / tau1;
  const Eigen::Matrix3d d_rotation = integrals.rotation[1] / tau2 - integrals.rotation[0] / tau1;
  // p = p0 + v tau + F(tau) - B(tau) bias + tau^2 / 2 gravity.
  AccelRows rows;
  rows.a.leftCols<3>() = Eigen::Matrix3d::Identity();
  rows.a.rightCols<3>() = -d_rotation / scale;
  rows.b = (d_position - d_force) / scale;
  return rows;
}

struct AccelFit {
  Eigen::Vector3d gravity, bias;
  std::vector<double> residuals;
};

AccelFit SolveAccel(const std::vector<AccelRows>& windows) {
  Eigen::MatrixXd a(3 * windows.size() + 3, 6);
  Eigen::VectorXd b(3 * windows.size() + 3);
  for (size_t i = 0; i < windows.size(); ++i) {
    a.middleRows<3>(3 * i) = windows[i].a;
    b.segment<3>(3 * i) = windows[i].b;
  }
  a.bottomRows<3>().setZero();
  a.bottomRightCorner<3, 3>() = kAccelBiasPriorWeight * Eigen::Matrix3d::Identity();
  b.tail<3>().setZero();
  const Eigen::VectorXd x = a.colPivHouseholderQr().solve(b);
  AccelFit fit;
  fit.gravity = x.head<3>();
  fit.bias = x.tail<3>();
  for (const AccelRows& w : windows) fit.residuals.push_back((w.a * x - w.b).norm());
  return fit;
}

absl::Status CalibrateAccelerometer(const std::vector<FrameLocalization>& frames, const std::vector<ImuSample>& imu,
                                    const InertialFillOptions& options, double frame_interval_s,
                                    ImuCalibration* out) {
  const size_t half = std::max<size_t>(1, std::lround(0.5 * options.accel_window_s / frame_interval_s));
  std::vector<AccelRows> windows;
  for (size_t first = 0; first + 2 * half < frames.size(); first += std::max<size_t>(1, half / 2)) {
    const size_t middle = first + half, last = first + 2 * half;
    if (!AllLocalized(frames, first, last)) continue;
    if (Seconds(frames[last].timestamp_ns - frames[first].timestamp_ns) >
        kMaxWindowStretch * 2 * half * frame_interval_s) {
      continue;
    }
    if (!ImuCovers(imu, frames[first].timestamp_ns, frames[last].timestamp_ns, options.max_imu_interval_s)) continue;
    windows.push_back(AccelWindow(frames, imu, out->camera_from_imu, first, middle, last));
  }
  if (static_cast<int>(windows.size()) < kMinAccelWindows) {
    return absl::FailedPreconditionError(absl::StrCat("too few localized stretches of ", options.accel_window_s,
                                                      " s to calibrate the accelerometer (", windows.size(), ", ",
                                                      kMinAccelWindows, " needed)"));
  }
  const AccelFit fit = FitWithoutOutliers(windows, kMinAccelWindows, SolveAccel);
  out->gravity_world_m_s2 = fit.gravity;
  out->accel_bias_m_s2 = fit.bias;
  out->accel_windows = static_cast<int>(fit.residuals.size());
  out->accel_residual_m_s2 = Rms(fit.residuals);
  const double gravity_error = std::abs(fit.gravity.norm() / kStandardGravityMS2 - 1);
  if (gravity_error > options.max_gravity_error_ratio) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "gravity from the accelerometer and the localized frames comes out %.2f m/s^2, not 9.81: the accelerometer "
        "does not follow the frames (a scale or unit error, or a model that is not metric?)",
        fit.gravity.norm()));
  }
  return absl::OkStatus();
}

// ---------------------------------------------------------------- one gap
struct Anchors {
  std::vector<size_t> before;  // ascending
  std::vector<size_t> after;   // ascending
};

Anchors FindAnchors(const std::vector<FrameLocalization>& frames, size_t frame_before, size_t frame_after,
                    double window_s) {
  Anchors anchors;
  for (size_t i = frame_before + 1; i-- > 0;) {
    if (!IsVisionPose(frames[i]) ||
        Seconds(frames[frame_before].timestamp_ns - frames[i].timestamp_ns) > window_s) {
      break;
    }
    anchors.before.insert(anchors.before.begin(), i);
  }
  for (size_t i = frame_after; i < frames.size(); ++i) {
    if (!IsVisionPose(frames[i]) || Seconds(frames[i].timestamp_ns - frames[frame_after].timestamp_ns) > window_s) {
      break;
    }
    anchors.after.push_back(i);
  }
  return anchors;
}

// The angular velocity the gyroscope sample reads, unbiased, in camera axes (rad/s).
Eigen::Vector3d CameraRate(const ImuSample& sample, const ImuCalibration& calibration) {
  return calibration.camera_from_imu * (sample.gyro_rad_s - calibration.gyro_bias_rad_s);
}

// The gyroscope from the frame before to the frame after, corrected (in proportion to time,
// about world axes) onto the frame after's orientation. Returns the correction's angle.
double PropagateOrientation(const std::vector<FrameLocalization>& frames, const std::vector<ImuSample>& imu,
                            const ImuCalibration& calibration, size_t frame_before, size_t frame_after,
                            OrientationTrack* track) {
  const int64_t t_a = frames[frame_before].timestamp_ns, t_b = frames[frame_after].timestamp_ns;
  std::vector<std::pair<int64_t, Eigen::Quaterniond>> predicted = {{t_a, frames[frame_before].world_from_camera.rotation}};
  std::vector<int64_t> grid;
  for (size_t j = CoveringSample(imu, t_a); j < imu.size() && imu[j].timestamp_ns < t_b; ++j) {
    if (imu[j].timestamp_ns > t_a) grid.push_back(imu[j].timestamp_ns);
  }
  grid.push_back(t_b);
  Eigen::Quaterniond rotation = predicted.front().second;
  int64_t t_prev = t_a;
  for (int64_t t : grid) {
    const size_t j = CoveringSample(imu, t);
    const Eigen::Vector3d omega_camera = CameraRate(imu[j], calibration);
    rotation = (rotation * RotationFromVector(omega_camera * Seconds(t - t_prev))).normalized();
    predicted.push_back({t, rotation});
    t_prev = t;
  }
  const Eigen::Vector3d correction =
      RotationVector(frames[frame_after].world_from_camera.rotation * predicted.back().second.inverse());
  const double span_s = Seconds(t_b - t_a);
  for (const auto& [t, q] : predicted) {
    track->Add(t, (RotationFromVector(correction * (Seconds(t - t_a) / span_s)) * q).normalized());
  }
  return kDegPerRad * correction.norm();
}

// The IMU's positions at `query_frames` (ascending): the accelerometer's double integral
// from the first of them, in world axes by `orientation`, minus gravity, plus a per-axis
// quadratic (start, velocity, a constant acceleration error) fitted by least squares to the
// vision positions of the anchors among them (is_anchor), which must be first and last.
struct ImuPositions {
  std::vector<Eigen::Vector3d> at_query;  // one per query frame
  double anchor_rms_m = 0;                // of the fit at the anchors
};

template <typename IsAnchorFn>
ImuPositions FitImuPositions(const std::vector<FrameLocalization>& frames, const std::vector<ImuSample>& imu,
                             const ImuCalibration& calibration, const OrientationTrack& orientation,
                             const std::vector<size_t>& query_frames, const IsAnchorFn& is_anchor) {
  std::vector<int64_t> queries;
  for (size_t i : query_frames) queries.push_back(frames[i].timestamp_ns);
  const int64_t t_start = queries.front(), t_end = queries.back();
  const DoubleIntegrals integrals = IntegrateTwice(imu, calibration.camera_from_imu, calibration.accel_bias_m_s2,
                                                   t_start, queries, [&](int64_t t) { return orientation.At(t); });
  const double span_s = Seconds(t_end - t_start);
  auto integrated = [&](size_t q) {
    const double tau = Seconds(queries[q] - t_start);
    return Eigen::Vector3d(integrals.force[q] + 0.5 * tau * tau * calibration.gravity_world_m_s2);
  };
  size_t anchor_count = 0;
  for (size_t i : query_frames) anchor_count += is_anchor(i) ? 1 : 0;
  Eigen::MatrixXd design(anchor_count, 3);
  Eigen::MatrixXd targets(anchor_count, 3);
  for (size_t q = 0, row = 0; q < query_frames.size(); ++q) {
    const size_t i = query_frames[q];
    if (!is_anchor(i)) continue;
    const double s = Seconds(queries[q] - t_start) / span_s;  // normalized for conditioning
    design.row(row) << 1, s, s * s;
    targets.row(row) = (frames[i].world_from_camera.translation - integrated(q)).transpose();
    ++row;
  }
  const Eigen::MatrixXd coefficients = design.colPivHouseholderQr().solve(targets);
  ImuPositions out;
  out.anchor_rms_m = std::sqrt((design * coefficients - targets).rowwise().squaredNorm().mean());
  for (size_t q = 0; q < query_frames.size(); ++q) {
    const double s = Seconds(queries[q] - t_start) / span_s;
    out.at_query.push_back(integrated(q) + (Eigen::RowVector3d(1, s, s * s) * coefficients).transpose());
  }
  return out;
}

// A frame whose pose the IMU now gives: tracked, `inertial`, no vision inliers.
void SetInertialPose(const Rigid3d& world_from_camera, FrameLocalization* frame) {
  frame->status = FrameStatus::kTracked;
  frame->inertial = true;
  frame->bridged = false;
  frame->inliers = 0;
  frame->matches = 0;
  frame->flow_world_from_camera.reset();
  frame->world_from_camera = world_from_camera;
}

// The IMU's poses for the query frames that are not anchors.
template <typename IsAnchorFn>
void SetInertialPoses(const OrientationTrack& orientation, const std::vector<size_t>& query_frames,
                      const ImuPositions& positions, const IsAnchorFn& is_anchor, std::vector<FrameLocalization>& frames) {
  for (size_t q = 0; q < query_frames.size(); ++q) {
    if (is_anchor(query_frames[q])) continue;
    FrameLocalization& frame = frames[query_frames[q]];
    SetInertialPose(Rigid3d(orientation.At(frame.timestamp_ns), positions.at_query[q]), &frame);
  }
}

// Fills frames (frame_before, frame_after) exclusive, or says why not.
void FillGap(std::vector<FrameLocalization>& frames, const std::vector<ImuSample>& imu,
             const ImuCalibration& calibration, const InertialFillOptions& options, InertialGap* gap) {
  const size_t frame_after = gap->first_frame + gap->frames;
  size_t frame_before = gap->first_frame - 1;
  const int64_t t_after = frames[frame_after].timestamp_ns;
  auto imu_covers_from = [&](size_t start) {
    return ImuCovers(imu, frames[start].timestamp_ns, t_after, options.max_imu_interval_s);
  };
  if (!imu_covers_from(frame_before)) {
    gap->reason = absl::StrFormat("the IMU stream does not cover it without a pause over %.0f ms",
                                  1e3 * options.max_imu_interval_s);
    return;
  }
  auto mismatch_deg = [&](size_t start) {
    OrientationTrack scratch;
    return PropagateOrientation(frames, imu, calibration, start, frame_after, &scratch);
  };
  // Vision degrades into a loss (that is why it was lost): flow on few or projected landmarks
  // drifts. When the gyroscope misses the frame after from the frame before by more than
  // vision's noise, the fill starts from an earlier frame, up to max_replace_s before, and
  // replaces the frames between.
  const double first_mismatch_deg = mismatch_deg(frame_before);
  if (first_mismatch_deg > options.replace_above_mismatch_deg) {
    // Every start within max_replace_s; the latest one that meets the frame after about as
    // well as the best (within replace_start_tolerance_deg, vision's own noise) is taken:
    // the least drifted vision frame, and no more of vision replaced than that needs.
    std::vector<std::pair<size_t, double>> starts = {{frame_before, first_mismatch_deg}};
    for (size_t start = frame_before; start-- > 0;) {
      if (!IsVisionPose(frames[start]) || !imu_covers_from(start) ||
          Seconds(frames[gap->first_frame - 1].timestamp_ns - frames[start].timestamp_ns) > options.max_replace_s) {
        break;
      }
      starts.emplace_back(start, mismatch_deg(start));
    }
    double best_mismatch_deg = first_mismatch_deg;
    for (const auto& [start, mismatch] : starts) best_mismatch_deg = std::min(best_mismatch_deg, mismatch);
    size_t best_start = frame_before;
    for (const auto& [start, mismatch] : starts) {  // latest first
      if (mismatch <= best_mismatch_deg + options.replace_start_tolerance_deg) {
        best_start = start;
        break;
      }
    }
    if (best_mismatch_deg > options.max_end_rotation_mismatch_deg) {
      gap->reason = absl::StrFormat(
          "the gyroscope misses the frame after it by %.1f deg (at most %.1f), also from the frames up to %.1f s before "
          "it",
          first_mismatch_deg, options.max_end_rotation_mismatch_deg, options.max_replace_s);
      return;
    }
    frame_before = best_start;
  }
  gap->replaced_frames = gap->first_frame - 1 - frame_before;
  const Anchors anchors = FindAnchors(frames, frame_before, frame_after, options.anchor_window_s);
  if (static_cast<int>(std::min(anchors.before.size(), anchors.after.size())) < options.min_anchor_frames) {
    gap->reason = absl::StrFormat("%d localized frames before it and %d after (within %.1f s), %d needed on each side",
                                  anchors.before.size(), anchors.after.size(), options.anchor_window_s,
                                  options.min_anchor_frames);
    return;
  }
  const int64_t t_start = frames[anchors.before.front()].timestamp_ns;
  const int64_t t_end = frames[anchors.after.back()].timestamp_ns;
  if (!ImuCovers(imu, t_start, t_end, options.max_imu_interval_s)) {
    gap->reason = absl::StrFormat("the IMU stream does not cover it without a pause over %.0f ms",
                                  1e3 * options.max_imu_interval_s);
    return;
  }
  OrientationTrack orientation;
  for (size_t i : anchors.before) {
    if (i < frame_before) orientation.Add(frames[i].timestamp_ns, frames[i].world_from_camera.rotation);
  }
  gap->end_rotation_mismatch_deg = PropagateOrientation(frames, imu, calibration, frame_before, frame_after, &orientation);
  for (size_t i : anchors.after) {
    if (i > frame_after) orientation.Add(frames[i].timestamp_ns, frames[i].world_from_camera.rotation);
  }
  // Positions: the double integral plus a per-axis quadratic fitted to the anchors.
  std::vector<size_t> query_frames = anchors.before;
  for (size_t i = frame_before + 1; i < frame_after; ++i) query_frames.push_back(i);
  query_frames.insert(query_frames.end(), anchors.after.begin(), anchors.after.end());
  auto is_anchor = [&](size_t i) { return i <= frame_before || i >= frame_after; };
  const ImuPositions positions = FitImuPositions(frames, imu, calibration, orientation, query_frames, is_anchor);
  gap->anchor_position_rms_m = positions.anchor_rms_m;
  if (gap->anchor_position_rms_m > options.max_anchor_position_rms_m) {
    gap->reason = absl::StrFormat(
        "the accelerometer's path misses the localized frames around it by %.1f cm RMS (at most %.1f)",
        100 * gap->anchor_position_rms_m, 100 * options.max_anchor_position_rms_m);
    return;
  }
  SetInertialPoses(orientation, query_frames, positions, is_anchor, frames);
  gap->filled = true;
}

// ---------------------------------------------------------------- drift between searches
// A frame a full search found (not one the flow carried there, nor one this fill made).
bool IsConfirmed(const FrameLocalization& frame) {
  return frame.status == FrameStatus::kRelocalized && !frame.inertial;
}

// The confirmed frames within window_s of frame `from` (itself included), ascending, on the
// side `step` points to (-1 before, +1 after).
std::vector<size_t> ConfirmedFramesNear(const std::vector<FrameLocalization>& frames, size_t from, int step,
                                        double window_s) {
  std::vector<size_t> out;
  for (size_t i = from; i < frames.size(); i += step) {
    if (std::abs(Seconds(frames[i].timestamp_ns - frames[from].timestamp_ns)) > window_s) break;
    if (IsConfirmed(frames[i])) out.push_back(i);
  }
  if (step < 0) std::reverse(out.begin(), out.end());
  return out;
}

// Replaces the tracked frames between the confirmed frames a and b with the IMU's poses when
// vision drifted from them, or says why not.
void ReplaceDrift(std::vector<FrameLocalization>& frames, const std::vector<ImuSample>& imu,
                  const ImuCalibration& calibration, const InertialFillOptions& options, size_t a, size_t b,
                  InertialDriftStretch* stretch) {
  std::vector<size_t> anchors = ConfirmedFramesNear(frames, a, -1, options.drift_anchor_window_s);
  const std::vector<size_t> after = ConfirmedFramesNear(frames, b, +1, options.drift_anchor_window_s);
  if (static_cast<int>(std::min(anchors.size(), after.size())) < options.drift_min_anchor_frames) {
    stretch->reason = "too few searched frames around it";
    return;
  }
  anchors.insert(anchors.end(), after.begin(), after.end());
  if (!ImuCovers(imu, frames[anchors.front()].timestamp_ns, frames[anchors.back()].timestamp_ns,
                 options.max_imu_interval_s)) {
    stretch->reason = "the IMU stream does not cover it";
    return;
  }
  // The orientation through the whole window: the gyroscope between each two searched frames,
  // corrected onto the later one (the accelerometer needs it around the stretch too).
  OrientationTrack orientation;
  for (size_t k = 0; k + 1 < anchors.size(); ++k) {
    const double mismatch_deg =
        PropagateOrientation(frames, imu, calibration, anchors[k], anchors[k + 1], &orientation);
    if (anchors[k] == a) stretch->end_rotation_mismatch_deg = mismatch_deg;
  }
  if (stretch->end_rotation_mismatch_deg > options.drift_max_end_mismatch_deg) {
    stretch->reason = "the gyroscope misses the search at its end";
    return;
  }
  for (size_t i = a + 1; i < b; ++i) {
    const Eigen::Quaterniond imu_rotation = orientation.At(frames[i].timestamp_ns);
    stretch->max_vision_deviation_deg = std::max(
        stretch->max_vision_deviation_deg,
        kDegPerRad * RotationVector(frames[i].world_from_camera.rotation * imu_rotation.inverse()).norm());
  }
  if (stretch->max_vision_deviation_deg <= options.drift_replace_above_deg) {
    stretch->reason = "vision agrees with the IMU";
    return;
  }
  std::vector<size_t> query_frames;
  for (size_t i : anchors) {
    if (i == b) {
      for (size_t j = a + 1; j < b; ++j) query_frames.push_back(j);
    }
    query_frames.push_back(i);
  }
  auto is_anchor = [&](size_t i) { return i <= a || i >= b; };
  const ImuPositions positions = FitImuPositions(frames, imu, calibration, orientation, query_frames, is_anchor);
  stretch->anchor_position_rms_m = positions.anchor_rms_m;
  if (positions.anchor_rms_m > options.max_anchor_position_rms_m) {
    stretch->reason = "the accelerometer's path misses the searched frames around it";
    return;
  }
  SetInertialPoses(orientation, query_frames, positions, is_anchor, frames);
  stretch->replaced = true;
}

// Every stretch of tracked vision frames between two consecutive confirmed frames, up to
// drift_max_s long; the others are left to vision.
std::vector<InertialDriftStretch> ReplaceDriftBetweenSearches(std::vector<FrameLocalization>& frames,
                                                              const std::vector<ImuSample>& imu,
                                                              const ImuCalibration& calibration,
                                                              const InertialFillOptions& options) {
  std::vector<size_t> confirmed;
  for (size_t i = 0; i < frames.size(); ++i) {
    if (IsConfirmed(frames[i])) confirmed.push_back(i);
  }
  std::vector<InertialDriftStretch> stretches;
  for (size_t k = 0; k + 1 < confirmed.size(); ++k) {
    const size_t a = confirmed[k], b = confirmed[k + 1];
    if (b - a < 2) continue;
    const double seconds = Seconds(frames[b].timestamp_ns - frames[a].timestamp_ns);
    bool all_vision = true;
    for (size_t i = a + 1; i < b; ++i) all_vision = all_vision && IsVisionPose(frames[i]);
    if (!all_vision || seconds > options.drift_max_s) continue;
    InertialDriftStretch stretch;
    stretch.first_frame = a + 1;
    stretch.frames = b - a - 1;
    stretch.seconds = seconds;
    ReplaceDrift(frames, imu, calibration, options, a, b, &stretch);
    stretches.push_back(stretch);
  }
  return stretches;
}

// The camera's rotation from t0 to t1 (t0 < t1) by the gyroscope: R(t1) = R(t0) * this.
Eigen::Quaterniond GyroRotation(const std::vector<ImuSample>& imu, const ImuCalibration& calibration, int64_t t0_ns,
                                int64_t t1_ns) {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  int64_t t_prev = t0_ns;
  for (size_t j = CoveringSample(imu, t0_ns); j < imu.size() && t_prev < t1_ns; ++j) {
    const int64_t t = std::min(imu[j].timestamp_ns, t1_ns);
    if (t <= t_prev) continue;
    const Eigen::Vector3d omega_camera = CameraRate(imu[j], calibration);
    rotation = (rotation * RotationFromVector(omega_camera * Seconds(t - t_prev))).normalized();
    t_prev = t;
  }
  return rotation;
}

// The tracked frames from the searched frame c outward (step -1 back, +1 on), up to
// drift_max_s, when they end at a lost frame or the recording's end (one-sided); else none.
std::vector<size_t> OneSidedRun(const std::vector<FrameLocalization>& frames, size_t c, int step, double max_s) {
  std::vector<size_t> run;
  size_t i = c + step;
  for (; i < frames.size(); i += step) {
    if (frames[i].status != FrameStatus::kTracked || frames[i].inertial) break;
    if (std::abs(Seconds(frames[i].timestamp_ns - frames[c].timestamp_ns)) > max_s) break;
    run.push_back(i);
  }
  const bool one_sided = i >= frames.size() || frames[i].status == FrameStatus::kLost;
  return one_sided ? run : std::vector<size_t>{};
}

// The first of `run` (going away from c) whose rotation strays from the gyroscope's,
// integrated from c one frame interval at a time, by more than max_deg; run.size() if none.
size_t FirstStrayingFrame(const std::vector<FrameLocalization>& frames, const std::vector<ImuSample>& imu,
                          const ImuCalibration& calibration, size_t c, const std::vector<size_t>& run, double max_deg) {
  Eigen::Quaterniond rotation = frames[c].world_from_camera.rotation;
  int64_t t_prev = frames[c].timestamp_ns;
  for (size_t k = 0; k < run.size(); ++k) {
    const int64_t t = frames[run[k]].timestamp_ns;
    rotation = t > t_prev ? (rotation * GyroRotation(imu, calibration, t_prev, t)).normalized()
                          : (rotation * GyroRotation(imu, calibration, t, t_prev).inverse()).normalized();
    t_prev = t;
    if (kDegPerRad * RotationVector(frames[run[k]].world_from_camera.rotation * rotation.inverse()).norm() > max_deg) {
      return k;
    }
  }
  return run.size();
}

// Tracked frames with a searched frame on one side only (the flow carried them from it into
// the start or the end of the recording, or a loss that stays lost: the backward fill's
// frames before the first search): no second search to fit the IMU to, so the gyroscope
// only referees. From the first frame (going away from the search) whose rotation strays
// from the gyroscope's by more than drift_refuse_above_deg, they are lost again. Returns the
// frames refused.
int RefuseOneSidedDrift(std::vector<FrameLocalization>& frames, const std::vector<ImuSample>& imu,
                        const ImuCalibration& calibration, const InertialFillOptions& options) {
  int refused = 0;
  for (size_t c = 0; c < frames.size(); ++c) {
    if (!IsConfirmed(frames[c])) continue;
    for (const int step : {-1, +1}) {
      const std::vector<size_t> run = OneSidedRun(frames, c, step, options.drift_max_s);
      if (run.empty()) continue;
      const int64_t far_ns = frames[run.back()].timestamp_ns, c_ns = frames[c].timestamp_ns;
      if (!ImuCovers(imu, std::min(far_ns, c_ns), std::max(far_ns, c_ns), options.max_imu_interval_s)) continue;
      for (size_t k = FirstStrayingFrame(frames, imu, calibration, c, run, options.drift_refuse_above_deg);
           k < run.size(); ++k) {
        FrameLocalization lost;
        lost.timestamp_ns = frames[run[k]].timestamp_ns;
        frames[run[k]] = lost;
        ++refused;
      }
    }
  }
  return refused;
}

std::vector<InertialGap> LostStretches(const std::vector<FrameLocalization>& frames) {
  std::vector<InertialGap> gaps;
  for (const LostRun& run : LostRuns(frames)) {
    InertialGap gap;
    gap.first_frame = run.first;
    gap.frames = run.count;
    const size_t after = run.first + run.count;
    if (run.first > 0 && after < frames.size()) {
      gap.seconds = Seconds(frames[after].timestamp_ns - frames[run.first - 1].timestamp_ns);
    }
    gaps.push_back(gap);
  }
  return gaps;
}

}  // namespace

absl::StatusOr<ImuSamples> ImuSamplesFromStream(const ExtraStream& stream) {
  auto column = [&](const std::string& name) -> std::optional<size_t> {
    auto it = std::find(stream.columns.begin(), stream.columns.end(), name);
    if (it == stream.columns.end()) return std::nullopt;
    return it - stream.columns.begin();
  };
  struct Source {
    std::array<size_t, 3> columns;
    double scale;
  };
  auto find = [&](const std::string& quantity, const std::array<std::pair<std::string, double>, 2>& units)
      -> absl::StatusOr<Source> {
    for (const auto& [unit, scale] : units) {
      std::optional<size_t> x = column(quantity + "_x_" + unit), y = column(quantity + "_y_" + unit),
                            z = column(quantity + "_z_" + unit);
      if (x && y && z) return Source{{*x, *y, *z}, scale};
    }
    return absl::InvalidArgumentError(absl::StrCat("stream '", stream.name, "': no ", quantity, "_{x,y,z}_",
                                                   units[0].first, " or _", units[1].first, " columns"));
  };
  A3D_ASSIGN_OR_RETURN(const Source gyro, find("gyro", {{{"deg_s", M_PI / 180}, {"rad_s", 1.0}}}));
  A3D_ASSIGN_OR_RETURN(const Source accel, find("accel", {{{"g", kStandardGravityMS2}, {"m_s2", 1.0}}}));
  const size_t width = stream.columns.size();
  if (stream.values.size() != stream.timestamps_ns.size() * width) {
    return absl::InvalidArgumentError(absl::StrCat("stream '", stream.name, "': ", stream.values.size(),
                                                   " values for ", stream.timestamps_ns.size(), " rows of ", width));
  }
  ImuSamples out;
  for (size_t row = 0; row < stream.timestamps_ns.size(); ++row) {
    const double* values = stream.values.data() + row * width;
    ImuSample sample;
    sample.timestamp_ns = stream.timestamps_ns[row];
    for (int axis = 0; axis < 3; ++axis) {
      sample.gyro_rad_s[axis] = gyro.scale * values[gyro.columns[axis]];
      sample.accel_m_s2[axis] = accel.scale * values[accel.columns[axis]];
    }
    if (!sample.gyro_rad_s.allFinite() || !sample.accel_m_s2.allFinite()) {
      ++out.skipped_rows;
      continue;
    }
    if (!out.samples.empty() && sample.timestamp_ns <= out.samples.back().timestamp_ns) {
      return absl::InvalidArgumentError(absl::StrCat("stream '", stream.name, "': row ", row + 1, " timestamp ",
                                                     sample.timestamp_ns, " ns is not after the previous sample's ",
                                                     out.samples.back().timestamp_ns));
    }
    out.samples.push_back(sample);
  }
  return out;
}

absl::StatusOr<ImuCalibration> CalibrateImu(const std::vector<FrameLocalization>& frames,
                                            const std::vector<ImuSample>& imu, const InertialFillOptions& options) {
  if (imu.size() < 2) return absl::FailedPreconditionError("the IMU stream has fewer than 2 samples");
  const double frame_interval_s = MedianFrameIntervalS(frames);
  if (frame_interval_s <= 0) return absl::FailedPreconditionError("fewer than 2 frames");
  ImuCalibration calibration;
  A3D_RETURN_IF_ERROR(CalibrateRotation(frames, imu, options, frame_interval_s, &calibration));
  A3D_RETURN_IF_ERROR(CalibrateAccelerometer(frames, imu, options, frame_interval_s, &calibration));
  return calibration;
}

absl::StatusOr<InertialFillReport> FillLostFramesFromImu(std::vector<FrameLocalization>* frames,
                                                         const std::vector<ImuSample>& imu,
                                                         const InertialFillOptions& options) {
  InertialFillReport report;
  report.gaps = LostStretches(*frames);
  if (report.gaps.empty() && !options.replace_drift) return report;
  A3D_ASSIGN_OR_RETURN(report.calibration, CalibrateImu(*frames, imu, options));
  for (InertialGap& gap : report.gaps) {
    if (gap.first_frame == 0 || gap.first_frame + gap.frames == frames->size()) {
      gap.reason = "no localized frame on one side (the start or the end of the recording)";
    } else if (gap.seconds > options.max_gap_s) {
      gap.reason = absl::StrFormat("%.1f s long, longer than max_gap_s (%.1f)", gap.seconds, options.max_gap_s);
    } else {
      FillGap(*frames, imu, report.calibration, options, &gap);
    }
    if (gap.filled) {
      report.filled_frames += static_cast<int>(gap.frames);
      report.replaced_frames += static_cast<int>(gap.replaced_frames);
    }
  }
  if (options.replace_drift) {
    report.drift = ReplaceDriftBetweenSearches(*frames, imu, report.calibration, options);
    for (const InertialDriftStretch& stretch : report.drift) {
      if (stretch.replaced) report.drift_replaced_frames += static_cast<int>(stretch.frames);
    }
    report.drift_refused_frames = RefuseOneSidedDrift(*frames, imu, report.calibration, options);
  }
  return report;
}

}  // namespace a3d::localization

#include "core/slam/optimization.h"

#include <array>
#include <cmath>
#include <numeric>
#include <optional>
#include <string>
#include <string_view>

#include <ceres/ceres.h>
#include <Eigen/Geometry>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "core/util/status.h"

namespace a3d::slam {
namespace {

// Parameterization (all three problems): a pose is one 7-vector parameter block
// [qx qy qz qw tx ty tz], the unit quaternion in Eigen's coefficient order followed by the
// translation, on ceres::ProductManifold<EigenQuaternionManifold, EuclideanManifold<3>>.
// Quaternions have no singular rotations (angle-axis degenerates at 2*pi and needs care near
// pi), and one block per pose keeps the Schur structure small. RefinePose and BundleAdjust
// optimize camera_from_world (projection is then q * p + t); the pose graph optimizes
// world_from_node, the frame its edges are written in.
using PoseBlock = std::array<double, 7>;
using PoseManifold = ceres::ProductManifold<ceres::EigenQuaternionManifold,
                                            ceres::EuclideanManifold<3>>;

// Points closer than this to the camera plane (or behind it) are projected as if at this
// depth: the residual stays finite and large, so Huber caps their pull, and they are counted
// as outliers.
constexpr double kMinDepthM = 1e-3;

// Up to this many free poses BA solves the reduced camera system (6 * poses unknowns) with
// DENSE_SCHUR: at 10 poses / 5000 points it was as fast as SPARSE_SCHUR and ITERATIVE_SCHUR
// (all ~150-200 ms on a loaded 2-core machine) without a fill-reducing ordering step; beyond
// this the dense factorization grows with the cube of the pose count.
constexpr int kMaxPosesForDenseSchur = 40;

PoseBlock ToBlock(const Rigid3d& b_from_a) {
  const Eigen::Quaterniond q = b_from_a.rotation.normalized();
  return {q.x(), q.y(), q.z(), q.w(), b_from_a.translation.x(), b_from_a.translation.y(),
          b_from_a.translation.z()};
}

Rigid3d FromBlock(const PoseBlock& block) {
  return Rigid3d(Eigen::Quaterniond(block[3], block[0], block[1], block[2]),
                 Eigen::Vector3d(block[4], block[5], block[6]));
}

// Missing depth is <= 0 by the header's convention; NaN/inf from a sensor count as missing too.
bool HasDepth(const PointObservation& observation) {
  return std::isfinite(observation.depth_m) && observation.depth_m > 0;
}

// 1 / sigma(z) of the depth noise model in the header.
double DepthInverseSigma(double depth_m, const ResidualOptions& options) {
  return 1.0 / (options.depth_sigma_at_1m_m * depth_m * depth_m);
}

// ---- Residuals (templated for autodiff) ----

template <typename T>
Eigen::Matrix<T, 3, 1> TransformPoint(const T* b_from_a, const Eigen::Matrix<T, 3, 1>& p_a) {
  const Eigen::Map<const Eigen::Quaternion<T>> rotation(b_from_a);
  const Eigen::Map<const Eigen::Matrix<T, 3, 1>> translation(b_from_a + 4);
  return rotation * p_a + translation;
}

template <typename T>
void ReprojectionResidual(const Eigen::Matrix<T, 3, 1>& p_camera, const Eigen::Vector2d& observed,
                          double focal_px, T* residual) {
  const T z = p_camera.z() < T(kMinDepthM) ? T(kMinDepthM) : p_camera.z();
  residual[0] = T(focal_px) * (p_camera.x() / z - T(observed.x()));
  residual[1] = T(focal_px) * (p_camera.y() / z - T(observed.y()));
}

// RefinePose: the point is a constant. `weight` points at this observation's inlier flag
// (1 or 0) so outlier rounds reuse one problem instead of rebuilding it.
struct PoseOnlyReprojection {
  Eigen::Vector3d p_world;
  Eigen::Vector2d observed;
  double focal_px;
  const double* weight;

  template <typename T>
  bool operator()(const T* camera_from_world, T* residual) const {
    ReprojectionResidual(TransformPoint(camera_from_world, p_world.cast<T>().eval()), observed,
                         focal_px * *weight, residual);
    return true;
  }
};

struct PoseOnlyDepth {
  Eigen::Vector3d p_world;
  double depth_m;
  double inverse_sigma;
  const double* weight;

  template <typename T>
  bool operator()(const T* camera_from_world, T* residual) const {
    const Eigen::Matrix<T, 3, 1> p_camera =
        TransformPoint(camera_from_world, p_world.cast<T>().eval());
    residual[0] = (p_camera.z() - T(depth_m)) * T(inverse_sigma * *weight);
    return true;
  }
};

struct BundleReprojection {
  Eigen::Vector2d observed;
  double focal_px;

  template <typename T>
  bool operator()(const T* camera_from_world, const T* point_world, T* residual) const {
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> p_world(point_world);
    ReprojectionResidual(TransformPoint(camera_from_world, Eigen::Matrix<T, 3, 1>(p_world)),
                         observed, focal_px, residual);
    return true;
  }
};

struct BundleDepth {
  double depth_m;
  double inverse_sigma;

  template <typename T>
  bool operator()(const T* camera_from_world, const T* point_world, T* residual) const {
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> p_world(point_world);
    const Eigen::Matrix<T, 3, 1> p_camera =
        TransformPoint(camera_from_world, Eigen::Matrix<T, 3, 1>(p_world));
    residual[0] = (p_camera.z() - T(depth_m)) * T(inverse_sigma);
    return true;
  }
};

// E = measured_i_from_j^-1 * (world_from_i^-1 * world_from_j); residual
// [w_t * t(E), w_r * 2 * vec(q(E))] with q(E) taken with w >= 0 so the rotation part is
// continuous (and equals the rotation vector to first order) up to a 180 degree error.
struct RelativePoseResidual {
  Eigen::Quaterniond j_from_i_measured_rotation;  // measured rotation, inverted
  Eigen::Vector3d i_from_j_measured_translation;
  double translation_weight;
  double rotation_weight;

  template <typename T>
  bool operator()(const T* world_from_i, const T* world_from_j, T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q_world_i(world_from_i);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t_world_i(world_from_i + 4);
    const Eigen::Map<const Eigen::Quaternion<T>> q_world_j(world_from_j);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t_world_j(world_from_j + 4);
    const Eigen::Quaternion<T> q_i_world = q_world_i.conjugate();
    const Eigen::Quaternion<T> q_i_j = q_i_world * q_world_j;
    const Eigen::Matrix<T, 3, 1> t_i_j = q_i_world * (t_world_j - t_world_i);
    const Eigen::Quaternion<T> q_measured_inverse = j_from_i_measured_rotation.cast<T>();
    Eigen::Quaternion<T> q_error = q_measured_inverse * q_i_j;
    const Eigen::Matrix<T, 3, 1> t_error =
        q_measured_inverse * (t_i_j - i_from_j_measured_translation.cast<T>());
    const T sign = q_error.w() < T(0) ? T(-2) : T(2);
    for (int k = 0; k < 3; ++k) {
      residual[k] = T(translation_weight) * t_error[k];
      residual[3 + k] = T(rotation_weight) * sign * q_error.vec()[k];
    }
    return true;
  }
};

// ---- Shared helpers ----

// Huber losses owned by the caller's stack (problems are built with
// loss_function_ownership = DO_NOT_TAKE_OWNERSHIP); a width <= 0 means plain least squares.
class OptionalHuber {
 public:
  explicit OptionalHuber(double width) {
    if (width > 0) loss_.emplace(width);
  }
  ceres::LossFunction* get() { return loss_ ? &*loss_ : nullptr; }

 private:
  std::optional<ceres::HuberLoss> loss_;
};

ceres::Problem::Options BorrowingProblemOptions() {
  ceres::Problem::Options options;
  options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  return options;
}

ceres::Solver::Options QuietSolverOptions(ceres::LinearSolverType linear_solver,
                                          int max_iterations, int num_threads) {
  ceres::Solver::Options options;
  options.linear_solver_type = linear_solver;
  options.max_num_iterations = max_iterations;
  options.num_threads = num_threads;
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  return options;
}

absl::Status SolveOrError(const ceres::Solver::Options& options, ceres::Problem* problem,
                          std::string_view what, ceres::Solver::Summary* summary) {
  ceres::Solve(options, problem, summary);
  if (summary->termination_type == ceres::FAILURE || !summary->IsSolutionUsable()) {
    return absl::InternalError(
        absl::StrCat(ToAbsl(what), ": Ceres failed: ", summary->message));
  }
  return absl::OkStatus();
}

int Iterations(const ceres::Solver::Summary& summary) {
  return summary.num_successful_steps + summary.num_unsuccessful_steps;
}

// Finite, with a quaternion that can be normalized (the public members can hold anything).
bool IsUsablePose(const Rigid3d& pose) {
  return pose.rotation.coeffs().allFinite() && pose.translation.allFinite() &&
         pose.rotation.norm() > 0.5;
}

absl::Status ValidateResidualOptions(const ResidualOptions& options, std::string_view where) {
  if (!(options.focal_px > 0) || !std::isfinite(options.focal_px)) {
    return absl::InvalidArgumentError(
        absl::StrCat(ToAbsl(where), ": residuals.focal_px must be > 0, got ", options.focal_px));
  }
  if (!(options.huber_px >= 0) || !(options.depth_huber >= 0)) {
    return absl::InvalidArgumentError(absl::StrCat(
        ToAbsl(where), ": residuals.huber_px and depth_huber must be >= 0 (0: no robust loss)"));
  }
  if (options.use_depth && !(options.depth_sigma_at_1m_m > 0)) {
    return absl::InvalidArgumentError(absl::StrCat(
        ToAbsl(where), ": residuals.depth_sigma_at_1m_m must be > 0 when use_depth is set"));
  }
  return absl::OkStatus();
}

absl::Status ValidateObservation(const PointObservation& observation, std::string_view where,
                                 size_t index) {
  if (!observation.normalized.allFinite()) {
    return absl::InvalidArgumentError(absl::StrCat(
        ToAbsl(where), ": observation ", index, " has non-finite normalized coordinates"));
  }
  return absl::OkStatus();
}

// Errors of one observation against a pose and point, as the residuals define them.
struct ObservationError {
  double reprojection_px = 0;
  double depth_sigmas = 0;  // |whitened depth error|; 0 without depth
  bool in_front = true;
};

ObservationError ComputeError(const PoseBlock& camera_from_world, const Eigen::Vector3d& p_world,
                              const PointObservation& observation,
                              const ResidualOptions& options) {
  const Eigen::Vector3d p_camera = TransformPoint(camera_from_world.data(), p_world);
  ObservationError error;
  Eigen::Vector2d residual;
  ReprojectionResidual(p_camera, observation.normalized, options.focal_px, residual.data());
  error.reprojection_px = residual.norm();
  error.in_front = p_camera.z() >= kMinDepthM;
  if (options.use_depth && HasDepth(observation)) {
    error.depth_sigmas = std::abs(p_camera.z() - observation.depth_m) *
                         DepthInverseSigma(observation.depth_m, options);
  }
  return error;
}

// ---- RefinePose ----

absl::Status ValidatePoseRefinement(const std::vector<Eigen::Vector3d>& points_world,
                                    const std::vector<PointObservation>& observations,
                                    const Rigid3d& initial, const PoseRefinementOptions& options,
                                    const std::vector<bool>& initial_inlier) {
  constexpr std::string_view kWhere = "RefinePose";
  if (points_world.size() != observations.size()) {
    return absl::InvalidArgumentError(absl::StrCat("RefinePose: ", points_world.size(),
                                                   " points but ", observations.size(),
                                                   " observations"));
  }
  if (!initial_inlier.empty() && initial_inlier.size() != observations.size()) {
    return absl::InvalidArgumentError(absl::StrCat("RefinePose: ", initial_inlier.size(),
                                                   " initial inlier flags for ",
                                                   observations.size(), " observations"));
  }
  if (observations.size() < 3) {
    return absl::InvalidArgumentError(absl::StrCat(
        "RefinePose: needs at least 3 observations, got ", observations.size()));
  }
  if (options.max_iterations < 1 || options.rounds < 1) {
    return absl::InvalidArgumentError("RefinePose: max_iterations and rounds must be >= 1");
  }
  if (!IsUsablePose(initial)) {
    return absl::InvalidArgumentError("RefinePose: initial_world_from_camera is not finite");
  }
  A3D_RETURN_IF_ERROR(ValidateResidualOptions(options.residuals, kWhere));
  for (size_t k = 0; k < observations.size(); ++k) {
    A3D_RETURN_IF_ERROR(ValidateObservation(observations[k], kWhere, k));
    if (!points_world[k].allFinite()) {
      return absl::InvalidArgumentError(
          absl::StrCat("RefinePose: point ", k, " is not finite"));
    }
  }
  return absl::OkStatus();
}

// Marks inliers against the current pose (weights 1/0) and returns whether any flag changed.
bool ClassifyInliers(const PoseBlock& camera_from_world,
                     const std::vector<Eigen::Vector3d>& points_world,
                     const std::vector<PointObservation>& observations,
                     const PoseRefinementOptions& options, std::vector<double>* weights,
                     PoseRefinementResult* result) {
  bool changed = false;
  result->num_inliers = 0;
  double sum_squared_px = 0;
  for (size_t k = 0; k < observations.size(); ++k) {
    const ObservationError error =
        ComputeError(camera_from_world, points_world[k], observations[k], options.residuals);
    const bool inlier = error.in_front && error.reprojection_px <= options.outlier_px &&
                        error.depth_sigmas <= options.outlier_depth_sigmas;
    changed |= (inlier != result->inlier[k]);
    result->inlier[k] = inlier;
    (*weights)[k] = inlier ? 1.0 : 0.0;
    if (inlier) {
      ++result->num_inliers;
      sum_squared_px += error.reprojection_px * error.reprojection_px;
    }
  }
  result->rms_reprojection_px =
      result->num_inliers > 0 ? std::sqrt(sum_squared_px / result->num_inliers) : 0.0;
  return changed;
}

}  // namespace

absl::StatusOr<PoseRefinementResult> RefinePose(const std::vector<Eigen::Vector3d>& points_world,
                                                const std::vector<PointObservation>& observations,
                                                const Rigid3d& initial_world_from_camera,
                                                const PoseRefinementOptions& options,
                                                const std::vector<bool>& initial_inlier) {
  A3D_RETURN_IF_ERROR(ValidatePoseRefinement(points_world, observations, initial_world_from_camera,
                                             options, initial_inlier));
  const ResidualOptions& residuals = options.residuals;
  PoseBlock camera_from_world = ToBlock(initial_world_from_camera.Inverse());
  // Observations start as inliers (or as the caller flagged them); later rounds set the
  // weight of outliers to zero and of inliers to one.
  PoseRefinementResult result;
  result.inlier = initial_inlier.empty() ? std::vector<bool>(observations.size(), true) : initial_inlier;
  std::vector<double> weights(observations.size());
  for (size_t k = 0; k < observations.size(); ++k) weights[k] = result.inlier[k] ? 1.0 : 0.0;

  PoseManifold manifold;
  OptionalHuber reprojection_loss(residuals.huber_px);
  OptionalHuber depth_loss(residuals.depth_huber);
  ceres::Problem::Options problem_options = BorrowingProblemOptions();
  problem_options.disable_all_safety_checks = true;  // one block, built right here
  ceres::Problem problem(problem_options);
  problem.AddParameterBlock(camera_from_world.data(), 7, &manifold);
  for (size_t k = 0; k < observations.size(); ++k) {
    const PointObservation& observation = observations[k];
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<PoseOnlyReprojection, 2, 7>(new PoseOnlyReprojection{
            points_world[k], observation.normalized, residuals.focal_px, &weights[k]}),
        reprojection_loss.get(), camera_from_world.data());
    if (residuals.use_depth && HasDepth(observation)) {
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<PoseOnlyDepth, 1, 7>(new PoseOnlyDepth{
              points_world[k], observation.depth_m,
              DepthInverseSigma(observation.depth_m, residuals), &weights[k]}),
          depth_loss.get(), camera_from_world.data());
    }
  }

  const ceres::Solver::Options solver_options =
      QuietSolverOptions(ceres::DENSE_QR, options.max_iterations, /*num_threads=*/1);
  for (int round = 0; round < options.rounds; ++round) {
    ceres::Solver::Summary summary;
    A3D_RETURN_IF_ERROR(SolveOrError(solver_options, &problem, "RefinePose", &summary));
    const bool changed = ClassifyInliers(camera_from_world, points_world, observations, options,
                                         &weights, &result);
    if (!changed) break;  // the next round would solve the same problem again
  }
  result.world_from_camera = FromBlock(camera_from_world).Inverse();
  return result;
}

namespace {

// ---- BundleAdjust ----

absl::Status ValidateBundleAdjustment(const BundleAdjustmentProblem& problem,
                                      const BundleAdjustmentOptions& options) {
  constexpr std::string_view kWhere = "BundleAdjust";
  if (problem.pose_fixed.size() != problem.world_from_camera.size()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "BundleAdjust: pose_fixed has ", problem.pose_fixed.size(), " entries for ",
        problem.world_from_camera.size(), " poses"));
  }
  if (options.max_iterations < 1 || options.num_threads < 1 ||
      !(options.max_solver_time_s > 0)) {
    return absl::InvalidArgumentError(
        "BundleAdjust: max_iterations, num_threads and max_solver_time_s must be positive");
  }
  A3D_RETURN_IF_ERROR(ValidateResidualOptions(options.residuals, kWhere));
  for (size_t k = 0; k < problem.world_from_camera.size(); ++k) {
    if (!IsUsablePose(problem.world_from_camera[k])) {
      return absl::InvalidArgumentError(absl::StrCat("BundleAdjust: pose ", k, " is not finite"));
    }
  }
  const int num_poses = static_cast<int>(problem.world_from_camera.size());
  const int num_points = static_cast<int>(problem.points_world.size());
  for (size_t k = 0; k < problem.observations.size(); ++k) {
    const BundleAdjustmentProblem::Observation& observation = problem.observations[k];
    if (observation.pose < 0 || observation.pose >= num_poses) {
      return absl::InvalidArgumentError(
          absl::StrCat("BundleAdjust: observation ", k, " refers to pose ", observation.pose,
                       " of ", num_poses));
    }
    if (observation.point < 0 || observation.point >= num_points) {
      return absl::InvalidArgumentError(
          absl::StrCat("BundleAdjust: observation ", k, " refers to point ", observation.point,
                       " of ", num_points));
    }
    if (!problem.points_world[observation.point].allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "BundleAdjust: point ", observation.point, " (observation ", k, ") is not finite"));
    }
    A3D_RETURN_IF_ERROR(ValidateObservation(observation.observation, kWhere, k));
  }
  return absl::OkStatus();
}

void AddBundleResiduals(const BundleAdjustmentProblem::Observation& observation,
                        const ResidualOptions& options, ceres::LossFunction* reprojection_loss,
                        ceres::LossFunction* depth_loss, double* camera_from_world,
                        double* point_world, ceres::Problem* problem) {
  const PointObservation& point_observation = observation.observation;
  problem->AddResidualBlock(
      new ceres::AutoDiffCostFunction<BundleReprojection, 2, 7, 3>(
          new BundleReprojection{point_observation.normalized, options.focal_px}),
      reprojection_loss, camera_from_world, point_world);
  if (options.use_depth && HasDepth(point_observation)) {
    problem->AddResidualBlock(
        new ceres::AutoDiffCostFunction<BundleDepth, 1, 7, 3>(new BundleDepth{
            point_observation.depth_m, DepthInverseSigma(point_observation.depth_m, options)}),
        depth_loss, camera_from_world, point_world);
  }
}

void FillBundleErrors(const BundleAdjustmentProblem& problem,
                      const std::vector<PoseBlock>& camera_from_world,
                      const ResidualOptions& options, BundleAdjustmentReport* report) {
  const size_t n = problem.observations.size();
  report->reprojection_error_px.resize(n);
  report->depth_error_sigmas.resize(n);
  for (size_t k = 0; k < n; ++k) {
    const BundleAdjustmentProblem::Observation& observation = problem.observations[k];
    const ObservationError error =
        ComputeError(camera_from_world[observation.pose], problem.points_world[observation.point],
                     observation.observation, options);
    report->reprojection_error_px[k] = error.reprojection_px;
    report->depth_error_sigmas[k] = error.depth_sigmas;
  }
}

}  // namespace

absl::StatusOr<BundleAdjustmentReport> BundleAdjust(BundleAdjustmentProblem* problem,
                                                    const BundleAdjustmentOptions& options) {
  if (problem == nullptr) return absl::InvalidArgumentError("BundleAdjust: problem is null");
  A3D_RETURN_IF_ERROR(ValidateBundleAdjustment(*problem, options));
  const size_t num_poses = problem->world_from_camera.size();
  std::vector<PoseBlock> camera_from_world(num_poses);
  for (size_t k = 0; k < num_poses; ++k) {
    camera_from_world[k] = ToBlock(problem->world_from_camera[k].Inverse());
  }
  BundleAdjustmentReport report;
  if (problem->observations.empty()) return report;

  PoseManifold manifold;
  OptionalHuber reprojection_loss(options.residuals.huber_px);
  OptionalHuber depth_loss(options.residuals.depth_huber);
  ceres::Problem ceres_problem(BorrowingProblemOptions());
  std::vector<bool> pose_used(num_poses, false);
  std::vector<bool> point_used(problem->points_world.size(), false);
  for (const BundleAdjustmentProblem::Observation& observation : problem->observations) {
    double* pose = camera_from_world[observation.pose].data();
    if (!pose_used[observation.pose]) {
      ceres_problem.AddParameterBlock(pose, 7, &manifold);
      pose_used[observation.pose] = true;
    }
    point_used[observation.point] = true;
    AddBundleResiduals(observation, options.residuals, reprojection_loss.get(), depth_loss.get(),
                       pose, problem->points_world[observation.point].data(), &ceres_problem);
  }

  // Schur ordering: points are eliminated first (group 0), then the cameras.
  auto* ordering = new ceres::ParameterBlockOrdering;
  int free_poses = 0;
  for (size_t k = 0; k < problem->points_world.size(); ++k) {
    if (point_used[k]) ordering->AddElementToGroup(problem->points_world[k].data(), 0);
  }
  for (size_t k = 0; k < num_poses; ++k) {
    if (!pose_used[k]) continue;
    ordering->AddElementToGroup(camera_from_world[k].data(), 1);
    if (problem->pose_fixed[k]) {
      ceres_problem.SetParameterBlockConstant(camera_from_world[k].data());
    } else {
      ++free_poses;
    }
  }
  ceres::Solver::Options solver_options = QuietSolverOptions(
      free_poses <= kMaxPosesForDenseSchur ? ceres::DENSE_SCHUR : ceres::SPARSE_SCHUR,
      options.max_iterations, options.num_threads);
  solver_options.linear_solver_ordering.reset(ordering);
  solver_options.max_solver_time_in_seconds = options.max_solver_time_s;
  ceres::Solver::Summary summary;
  A3D_RETURN_IF_ERROR(SolveOrError(solver_options, &ceres_problem, "BundleAdjust", &summary));

  // Fixed poses are not written back, so they stay bit-identical.
  for (size_t k = 0; k < num_poses; ++k) {
    if (pose_used[k] && !problem->pose_fixed[k]) {
      problem->world_from_camera[k] = FromBlock(camera_from_world[k]).Inverse();
    }
  }
  report.initial_cost = summary.initial_cost;
  report.final_cost = summary.final_cost;
  report.iterations = Iterations(summary);
  FillBundleErrors(*problem, camera_from_world, options.residuals, &report);
  return report;
}

namespace {

// ---- OptimizePoseGraph ----

absl::Status ValidatePoseGraph(const std::vector<Rigid3d>& world_from_node,
                               const std::vector<PoseGraphEdge>& edges,
                               const std::vector<int>& fixed_nodes,
                               const PoseGraphOptions& options) {
  const int num_nodes = static_cast<int>(world_from_node.size());
  if (options.max_iterations < 1 || options.num_threads < 1 || !(options.huber >= 0)) {
    return absl::InvalidArgumentError(
        "OptimizePoseGraph: max_iterations and num_threads must be >= 1, huber >= 0");
  }
  for (int k = 0; k < num_nodes; ++k) {
    if (!IsUsablePose(world_from_node[k])) {
      return absl::InvalidArgumentError(
          absl::StrCat("OptimizePoseGraph: node ", k, " is not finite"));
    }
  }
  for (size_t k = 0; k < fixed_nodes.size(); ++k) {
    if (fixed_nodes[k] < 0 || fixed_nodes[k] >= num_nodes) {
      return absl::InvalidArgumentError(absl::StrCat("OptimizePoseGraph: fixed_nodes[", k,
                                                     "] = ", fixed_nodes[k], " but there are ",
                                                     num_nodes, " nodes"));
    }
  }
  for (size_t k = 0; k < edges.size(); ++k) {
    const PoseGraphEdge& edge = edges[k];
    if (edge.i < 0 || edge.i >= num_nodes || edge.j < 0 || edge.j >= num_nodes) {
      return absl::InvalidArgumentError(absl::StrCat("OptimizePoseGraph: edge ", k, " (", edge.i,
                                                     ", ", edge.j, ") has a node outside [0, ",
                                                     num_nodes, ")"));
    }
    if (edge.i == edge.j) {
      return absl::InvalidArgumentError(
          absl::StrCat("OptimizePoseGraph: edge ", k, " connects node ", edge.i, " to itself"));
    }
    if (!(edge.translation_weight > 0) || !(edge.rotation_weight > 0) ||
        !std::isfinite(edge.translation_weight) || !std::isfinite(edge.rotation_weight) ||
        !IsUsablePose(edge.i_from_j)) {
      return absl::InvalidArgumentError(absl::StrCat(
          "OptimizePoseGraph: edge ", k, " needs finite positive weights and a finite i_from_j"));
    }
  }
  return absl::OkStatus();
}

ceres::CostFunction* MakeEdgeCost(const PoseGraphEdge& edge) {
  const Eigen::Quaterniond measured_rotation = edge.i_from_j.rotation.normalized();
  return new ceres::AutoDiffCostFunction<RelativePoseResidual, 6, 7, 7>(
      new RelativePoseResidual{measured_rotation.conjugate(), edge.i_from_j.translation,
                               edge.translation_weight, edge.rotation_weight});
}

}  // namespace

absl::StatusOr<PoseGraphReport> OptimizePoseGraph(std::vector<Rigid3d>* world_from_node,
                                                  const std::vector<PoseGraphEdge>& edges,
                                                  const std::vector<int>& fixed_nodes,
                                                  const PoseGraphOptions& options) {
  if (world_from_node == nullptr) {
    return absl::InvalidArgumentError("OptimizePoseGraph: world_from_node is null");
  }
  A3D_RETURN_IF_ERROR(ValidatePoseGraph(*world_from_node, edges, fixed_nodes, options));
  PoseGraphReport report;
  if (edges.empty()) return report;
  const size_t num_nodes = world_from_node->size();
  std::vector<PoseBlock> blocks(num_nodes);
  std::vector<bool> used(num_nodes, false);
  PoseManifold manifold;
  OptionalHuber loss(options.huber);
  ceres::Problem problem(BorrowingProblemOptions());
  for (const PoseGraphEdge& edge : edges) {
    for (const int node : {edge.i, edge.j}) {
      if (used[node]) continue;
      used[node] = true;
      blocks[node] = ToBlock((*world_from_node)[node]);
      problem.AddParameterBlock(blocks[node].data(), 7, &manifold);
    }
    problem.AddResidualBlock(MakeEdgeCost(edge), loss.get(), blocks[edge.i].data(),
                             blocks[edge.j].data());
  }
  std::vector<bool> fixed(num_nodes, false);
  if (fixed_nodes.empty()) fixed[0] = true;
  for (const int node : fixed_nodes) fixed[node] = true;
  for (size_t k = 0; k < num_nodes; ++k) {
    if (used[k] && fixed[k]) problem.SetParameterBlockConstant(blocks[k].data());
  }

  const ceres::Solver::Options solver_options = QuietSolverOptions(
      ceres::SPARSE_NORMAL_CHOLESKY, options.max_iterations, options.num_threads);
  ceres::Solver::Summary summary;
  A3D_RETURN_IF_ERROR(SolveOrError(solver_options, &problem, "OptimizePoseGraph", &summary));
  for (size_t k = 0; k < num_nodes; ++k) {
    if (used[k] && !fixed[k]) (*world_from_node)[k] = FromBlock(blocks[k]);
  }
  report.initial_cost = summary.initial_cost;
  report.final_cost = summary.final_cost;
  report.iterations = Iterations(summary);
  return report;
}

// Union-find over the poses, joined by the points they observe together.
void HoldUnanchoredGroups(const std::vector<int>& order, BundleAdjustmentProblem* problem) {
  const int poses = static_cast<int>(problem->world_from_camera.size());
  std::vector<int> parent(static_cast<size_t>(poses));
  std::iota(parent.begin(), parent.end(), 0);
  auto root = [&](int pose) {
    while (parent[pose] != pose) pose = parent[pose] = parent[parent[pose]];
    return pose;
  };
  std::vector<int> first_pose_of_point(problem->points_world.size(), -1);
  for (const BundleAdjustmentProblem::Observation& o : problem->observations) {
    int& first = first_pose_of_point[o.point];
    if (first < 0) first = o.pose;
    else parent[root(o.pose)] = root(first);
  }
  std::vector<bool> anchored(static_cast<size_t>(poses), false);
  std::vector<int> oldest(static_cast<size_t>(poses), -1);
  for (int pose = 0; pose < poses; ++pose) {
    const int group = root(pose);
    if (problem->pose_fixed[pose]) anchored[group] = true;
    if (oldest[group] < 0 || order[pose] < order[oldest[group]]) oldest[group] = pose;
  }
  for (int pose = 0; pose < poses; ++pose) {
    if (root(pose) == pose && !anchored[pose]) problem->pose_fixed[oldest[pose]] = true;
  }
}

}  // namespace a3d::slam

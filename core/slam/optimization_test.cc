#include "core/slam/optimization.h"

#include <cmath>
#include <fstream>
#include <string>
#include <random>
#include <vector>

#include <Eigen/Geometry>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace a3d::slam {
namespace {

constexpr double kFocalPx = 525;
constexpr double kDegToRad = M_PI / 180;

Eigen::Vector3d RandomUnitVector(std::mt19937* rng) {
  std::normal_distribution<double> normal(0, 1);
  Eigen::Vector3d v(normal(*rng), normal(*rng), normal(*rng));
  return v.normalized();
}

// `pose` moved by exactly `translation_m` and rotated by exactly `angle_deg`, in random
// directions.
Rigid3d Perturb(const Rigid3d& pose, double translation_m, double angle_deg, std::mt19937* rng) {
  const Eigen::Quaterniond delta(Eigen::AngleAxisd(angle_deg * kDegToRad, RandomUnitVector(rng)));
  return Rigid3d(delta * pose.rotation, pose.translation + translation_m * RandomUnitVector(rng));
}

Rigid3d MakePose(double angle_deg, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(angle_deg * kDegToRad, axis.normalized())),
                 t);
}

PointObservation Observe(const Rigid3d& world_from_camera, const Eigen::Vector3d& p_world) {
  const Eigen::Vector3d p_camera = world_from_camera.Inverse() * p_world;
  PointObservation observation;
  observation.normalized = p_camera.head<2>() / p_camera.z();
  observation.depth_m = p_camera.z();
  return observation;
}

// Points in the field of view (+-26 degrees) of `world_from_camera`, 1 to 4 m away.
std::vector<Eigen::Vector3d> PointsInView(const Rigid3d& world_from_camera, int count,
                                          std::mt19937* rng) {
  std::uniform_real_distribution<double> lateral(-0.5, 0.5);
  std::uniform_real_distribution<double> depth(1.0, 4.0);
  std::vector<Eigen::Vector3d> points;
  for (int k = 0; k < count; ++k) {
    const double z = depth(*rng);
    points.push_back(world_from_camera * Eigen::Vector3d(lateral(*rng) * z, lateral(*rng) * z, z));
  }
  return points;
}

// Adds pixel noise and the depth noise model of the header (sigma = 4 mm at 1 m).
void AddNoise(double pixel_sigma, PointObservation* observation, std::mt19937* rng) {
  std::normal_distribution<double> normal(0, 1);
  observation->normalized +=
      Eigen::Vector2d(normal(*rng), normal(*rng)) * (pixel_sigma / kFocalPx);
  const double z = observation->depth_m;
  observation->depth_m += normal(*rng) * 0.004 * z * z;
}

// ---- RefinePose ----

struct PoseScene {
  Rigid3d world_from_camera;
  std::vector<Eigen::Vector3d> points_world;
  std::vector<PointObservation> observations;
  std::vector<bool> is_outlier;
};

// 200 points, `pixel_sigma` noise, 20% gross outliers (moved 15-60 px, with a wrong depth).
PoseScene MakePoseScene(double pixel_sigma, std::mt19937* rng) {
  PoseScene scene;
  scene.world_from_camera = MakePose(40, {0.3, 1, 0.2}, {0.4, -0.2, 1.1});
  scene.points_world = PointsInView(scene.world_from_camera, 200, rng);
  std::uniform_real_distribution<double> uniform(0, 1);
  for (const Eigen::Vector3d& p_world : scene.points_world) {
    PointObservation observation = Observe(scene.world_from_camera, p_world);
    AddNoise(pixel_sigma, &observation, rng);
    const bool outlier = uniform(*rng) < 0.2;
    if (outlier) {
      const double shift_px = 15 + 45 * uniform(*rng);
      const double angle = 2 * M_PI * uniform(*rng);
      observation.normalized +=
          Eigen::Vector2d(std::cos(angle), std::sin(angle)) * (shift_px / kFocalPx);
      observation.depth_m = 1.0 + 3.0 * uniform(*rng);
    }
    scene.observations.push_back(observation);
    scene.is_outlier.push_back(outlier);
  }
  return scene;
}

PoseRefinementOptions RefinementOptions(bool use_depth) {
  PoseRefinementOptions options;
  options.residuals.focal_px = kFocalPx;
  options.residuals.use_depth = use_depth;
  options.rounds = 3;
  return options;
}

double FractionClassifiedCorrectly(const PoseScene& scene, const PoseRefinementResult& result) {
  int correct = 0;
  for (size_t k = 0; k < scene.is_outlier.size(); ++k) {
    correct += (result.inlier[k] != scene.is_outlier[k]);
  }
  return static_cast<double>(correct) / scene.is_outlier.size();
}

TEST(RefinePose, RecoversPoseAndRejectsOutliers) {
  std::mt19937 rng(7);
  const PoseScene scene = MakePoseScene(0.5, &rng);
  const Rigid3d initial = Perturb(scene.world_from_camera, 0.05, 3.0, &rng);
  const absl::StatusOr<PoseRefinementResult> result =
      RefinePose(scene.points_world, scene.observations, initial, RefinementOptions(false));
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_LT(TranslationDistance(result->world_from_camera, scene.world_from_camera), 0.005);
  EXPECT_LT(RotationDistanceDeg(result->world_from_camera, scene.world_from_camera), 0.1);
  EXPECT_GT(FractionClassifiedCorrectly(scene, *result), 0.95);
  int true_inliers = 0;
  for (const bool outlier : scene.is_outlier) true_inliers += !outlier;
  EXPECT_NEAR(result->num_inliers, true_inliers, 0.05 * scene.is_outlier.size());
  // 0.5 px per axis: the rms of the 2D error is about 0.5 * sqrt(2) = 0.71 px.
  EXPECT_GT(result->rms_reprojection_px, 0.5);
  EXPECT_LT(result->rms_reprojection_px, 0.9);
}

// Error of the camera centre along the true optical axis, where depth adds the most.
double OpticalAxisError(const Rigid3d& estimate, const Rigid3d& truth) {
  return (truth.Inverse() * estimate.translation).z();
}

// The reprojection residual is in pixels, i.e. it assumes 1 px noise, while the depth residual
// is whitened. With 1 px pixel noise both are weighted right and depth must help; (with 0.5 px
// noise depth is weighted 4x too strongly relative to the pixels and was measured to make the
// translation ~5% worse on average). One noisy sample can go either way, so this compares
// errors summed over 100 scenes: over 30 other seeds, depth cut the along-axis rms by 20% (at
// worst 4%) and the mean error by 7% (at worst 2%).
TEST(RefinePose, DepthResidualsDoNotMakeItWorse) {
  constexpr int kScenes = 100;
  double sum_error_without = 0;
  double sum_error_with = 0;
  double sum_squared_axis_error_without = 0;
  double sum_squared_axis_error_with = 0;
  for (int seed = 0; seed < kScenes; ++seed) {
    SCOPED_TRACE(seed);
    std::mt19937 rng(100 + seed);
    const PoseScene scene = MakePoseScene(1.0, &rng);
    const Rigid3d initial = Perturb(scene.world_from_camera, 0.05, 3.0, &rng);
    const auto without_depth =
        RefinePose(scene.points_world, scene.observations, initial, RefinementOptions(false));
    const auto with_depth =
        RefinePose(scene.points_world, scene.observations, initial, RefinementOptions(true));
    ASSERT_TRUE(without_depth.ok()) << without_depth.status();
    ASSERT_TRUE(with_depth.ok()) << with_depth.status();
    const Rigid3d& truth = scene.world_from_camera;
    const double error_with = TranslationDistance(with_depth->world_from_camera, truth);
    sum_error_without += TranslationDistance(without_depth->world_from_camera, truth);
    sum_error_with += error_with;
    sum_squared_axis_error_without +=
        std::pow(OpticalAxisError(without_depth->world_from_camera, truth), 2);
    sum_squared_axis_error_with +=
        std::pow(OpticalAxisError(with_depth->world_from_camera, truth), 2);
    EXPECT_LT(error_with, 0.005);
    EXPECT_LT(RotationDistanceDeg(with_depth->world_from_camera, truth), 0.1);
    EXPECT_GT(FractionClassifiedCorrectly(scene, *with_depth), 0.95);
  }
  printf("translation error: mean %.3f -> %.3f mm, rms along the axis %.3f -> %.3f mm\n",
         1e3 * sum_error_without / kScenes, 1e3 * sum_error_with / kScenes,
         1e3 * std::sqrt(sum_squared_axis_error_without / kScenes),
         1e3 * std::sqrt(sum_squared_axis_error_with / kScenes));
  EXPECT_LE(sum_squared_axis_error_with, sum_squared_axis_error_without);
  EXPECT_LE(sum_error_with, sum_error_without);
}

TEST(RefinePose, PointBehindCameraIsAnOutlier) {
  std::mt19937 rng(3);
  const Rigid3d world_from_camera = MakePose(-20, {0, 1, 0}, {0.1, 0.2, 0.3});
  std::vector<Eigen::Vector3d> points = PointsInView(world_from_camera, 50, &rng);
  std::vector<PointObservation> observations;
  for (const Eigen::Vector3d& p : points) observations.push_back(Observe(world_from_camera, p));
  // A match to a point 2 m behind the camera, observed as if in front.
  points.push_back(world_from_camera * Eigen::Vector3d(0.1, 0.1, -2.0));
  PointObservation bogus;
  bogus.normalized = Eigen::Vector2d(0.05, 0.05);
  observations.push_back(bogus);
  const auto result = RefinePose(points, observations, Perturb(world_from_camera, 0.02, 1, &rng),
                                 RefinementOptions(true));
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_FALSE(result->inlier.back());
  EXPECT_EQ(result->num_inliers, 50);
  EXPECT_LT(TranslationDistance(result->world_from_camera, world_from_camera), 1e-4);
}

TEST(RefinePose, RejectsTooFewOrMismatchedObservations) {
  const std::vector<Eigen::Vector3d> points = {{0, 0, 1}, {1, 0, 2}};
  const std::vector<PointObservation> observations(2);
  EXPECT_EQ(RefinePose(points, observations, Rigid3d(), {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  const std::vector<Eigen::Vector3d> three_points = {{0, 0, 1}, {1, 0, 2}, {0, 1, 3}};
  EXPECT_EQ(RefinePose(three_points, observations, Rigid3d(), {}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

struct RecordedPoseProblem {
  Rigid3d ransac_world_from_camera;
  Rigid3d true_world_from_camera;
  std::vector<Eigen::Vector3d> points_world;
  std::vector<PointObservation> observations;
  std::vector<bool> ransac_inlier;
};

Rigid3d ReadPoseLine(std::istream& in) {
  double v[7];
  for (double& value : v) in >> value;
  return Rigid3d(Eigen::Quaterniond(v[6], v[3], v[4], v[5]), Eigen::Vector3d(v[0], v[1], v[2]));
}

// testdata/relocalization_problem.txt (its header says what the columns are).
RecordedPoseProblem ReadRecordedPoseProblem() {
  std::ifstream in(std::string(A3D_SLAM_TESTDATA_DIR) + "/relocalization_problem.txt");
  EXPECT_TRUE(in) << "cannot open the recorded relocalization";
  std::string line;
  while (in.peek() == '#') std::getline(in, line);
  RecordedPoseProblem problem;
  problem.ransac_world_from_camera = ReadPoseLine(in);
  problem.true_world_from_camera = ReadPoseLine(in);
  double x, y, z, normalized_x, normalized_y, depth_m;
  int inlier;
  while (in >> x >> y >> z >> normalized_x >> normalized_y >> depth_m >> inlier) {
    problem.points_world.emplace_back(x, y, z);
    PointObservation observation;
    observation.normalized = Eigen::Vector2d(normalized_x, normalized_y);
    observation.depth_m = depth_m;
    problem.observations.push_back(observation);
    problem.ransac_inlier.push_back(inlier != 0);
  }
  return problem;
}

// A real relocalization (a3d-sim `paper`): 233 SIFT matches to a keyframe's landmarks, 110 of
// them wrong by hundreds of pixels (look-alike packages). Started with every match in play,
// Huber caps the pull of each wrong match but does not cancel it; together they dragged the
// pose 3.4 degrees off and the outlier round then kept the matches that fit the wrong pose.
// Started from RANSAC's pose and inliers, refinement must keep the right pose.
TEST(RefinePose, StartsFromTheGivenInliers) {
  const RecordedPoseProblem problem = ReadRecordedPoseProblem();
  ASSERT_EQ(problem.points_world.size(), 233u);
  PoseRefinementOptions options;  // the model builder's
  const auto from_ransac = RefinePose(problem.points_world, problem.observations, problem.ransac_world_from_camera,
                                      options, problem.ransac_inlier);
  ASSERT_TRUE(from_ransac.ok()) << from_ransac.status();
  const Rigid3d& truth = problem.true_world_from_camera;
  const double error_deg = RotationDistanceDeg(from_ransac->world_from_camera, truth);
  const auto from_all =
      RefinePose(problem.points_world, problem.observations, problem.ransac_world_from_camera, options);
  ASSERT_TRUE(from_all.ok()) << from_all.status();
  printf("rotation error: RANSAC %.3f deg; refined from its inliers %.3f deg, from all matches %.3f deg\n",
         RotationDistanceDeg(problem.ransac_world_from_camera, truth), error_deg,
         RotationDistanceDeg(from_all->world_from_camera, truth));
  EXPECT_LT(error_deg, 0.1);
  EXPECT_LT(TranslationDistance(from_ransac->world_from_camera, truth), 0.003);
  EXPECT_GE(from_ransac->num_inliers, 120);
}

TEST(RefinePose, RejectsInlierFlagsOfTheWrongCount) {
  const std::vector<Eigen::Vector3d> points = {{0, 0, 1}, {1, 0, 2}, {0, 1, 3}};
  const std::vector<PointObservation> observations(3);
  const absl::StatusOr<PoseRefinementResult> result =
      RefinePose(points, observations, Rigid3d(), {}, std::vector<bool>{true, false});
  ASSERT_EQ(result.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(result.status().message()), testing::HasSubstr("2 initial inlier flags for 3"));
}

// ---- BundleAdjust ----

struct BundleScene {
  std::vector<Rigid3d> world_from_camera;
  std::vector<Eigen::Vector3d> points_world;
  BundleAdjustmentProblem problem;
};

// `num_poses` cameras on an arc looking at a cloud of points around (0, 0, 3); every camera
// sees every point; every other observation has a depth.
BundleScene MakeBundleScene(int num_poses, int num_points, double pixel_sigma,
                            std::mt19937* rng) {
  BundleScene scene;
  for (int k = 0; k < num_poses; ++k) {
    const double yaw_deg = -15 + 30.0 * k / (num_poses - 1);
    const Rigid3d camera_about_target = MakePose(yaw_deg, {0, 1, 0}, Eigen::Vector3d::Zero());
    scene.world_from_camera.push_back(
        Rigid3d(Eigen::Quaterniond::Identity(), {0, 0, 3}) * camera_about_target *
        Rigid3d(Eigen::Quaterniond::Identity(), {0, 0.05 * k, -3}));
  }
  std::uniform_real_distribution<double> cube(-1, 1);
  for (int k = 0; k < num_points; ++k) {
    scene.points_world.emplace_back(cube(*rng), cube(*rng) * 0.8, 3 + cube(*rng));
  }
  BundleAdjustmentProblem& problem = scene.problem;
  problem.world_from_camera = scene.world_from_camera;
  problem.pose_fixed.assign(num_poses, false);
  problem.points_world = scene.points_world;
  for (int pose = 0; pose < num_poses; ++pose) {
    for (int point = 0; point < num_points; ++point) {
      BundleAdjustmentProblem::Observation observation{
          pose, point, Observe(scene.world_from_camera[pose], scene.points_world[point])};
      if (pixel_sigma > 0) AddNoise(pixel_sigma, &observation.observation, rng);
      if ((pose + point) % 2 == 1) observation.observation.depth_m = 0;
      problem.observations.push_back(observation);
    }
  }
  return scene;
}

void PerturbFreeVariables(double translation_m, double angle_deg, double point_m,
                          BundleAdjustmentProblem* problem, std::mt19937* rng) {
  for (size_t k = 0; k < problem->world_from_camera.size(); ++k) {
    if (!problem->pose_fixed[k]) {
      problem->world_from_camera[k] =
          Perturb(problem->world_from_camera[k], translation_m, angle_deg, rng);
    }
  }
  for (Eigen::Vector3d& p : problem->points_world) p += point_m * RandomUnitVector(rng);
}

BundleAdjustmentOptions BundleOptions() {
  BundleAdjustmentOptions options;
  options.residuals.focal_px = kFocalPx;
  options.max_iterations = 30;
  return options;
}

TEST(BundleAdjust, NoiseFreeProblemReturnsToTruth) {
  std::mt19937 rng(5);
  BundleScene scene = MakeBundleScene(6, 300, 0, &rng);
  BundleAdjustmentProblem& problem = scene.problem;
  problem.pose_fixed[0] = problem.pose_fixed[1] = true;
  PerturbFreeVariables(0.03, 2.0, 0.03, &problem, &rng);
  // An unobserved point must be left alone.
  problem.points_world.emplace_back(9, 9, 9);
  const auto report = BundleAdjust(&problem, BundleOptions());
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_GT(report->initial_cost, 1.0);
  EXPECT_LT(report->final_cost, 1e-9);
  // Scene scale is ~3 m; 1e-6 relative is 3 micrometres.
  for (int k = 0; k < 6; ++k) {
    SCOPED_TRACE(k);
    if (k < 2) {
      EXPECT_EQ(problem.world_from_camera[k].rotation.coeffs(),
                scene.world_from_camera[k].rotation.coeffs());
      EXPECT_EQ(problem.world_from_camera[k].translation, scene.world_from_camera[k].translation);
    }
    EXPECT_LT(TranslationDistance(problem.world_from_camera[k], scene.world_from_camera[k]),
              3e-6);
    EXPECT_LT(RotationDistanceDeg(problem.world_from_camera[k], scene.world_from_camera[k]),
              1e-6 / kDegToRad);
  }
  double max_point_error = 0;
  for (size_t k = 0; k < scene.points_world.size(); ++k) {
    max_point_error =
        std::max(max_point_error, (problem.points_world[k] - scene.points_world[k]).norm());
  }
  EXPECT_LT(max_point_error, 3e-6);
  EXPECT_EQ(problem.points_world.back(), Eigen::Vector3d(9, 9, 9));
  ASSERT_EQ(report->reprojection_error_px.size(), problem.observations.size());
  ASSERT_EQ(report->depth_error_sigmas.size(), problem.observations.size());
  for (size_t k = 0; k < problem.observations.size(); ++k) {
    EXPECT_LT(report->reprojection_error_px[k], 1e-4);
    EXPECT_LT(report->depth_error_sigmas[k], 1e-4);
  }
}

double MeanPoseError(const std::vector<Rigid3d>& a, const std::vector<Rigid3d>& b) {
  double sum = 0;
  for (size_t k = 0; k < a.size(); ++k) sum += TranslationDistance(a[k], b[k]);
  return sum / a.size();
}

TEST(BundleAdjust, NoisyProblemShrinksErrors) {
  std::mt19937 rng(9);
  BundleScene scene = MakeBundleScene(6, 300, 0.5, &rng);
  BundleAdjustmentProblem& problem = scene.problem;
  problem.pose_fixed[0] = problem.pose_fixed[1] = true;
  PerturbFreeVariables(0.03, 2.0, 0.03, &problem, &rng);
  const double initial_pose_error =
      MeanPoseError(problem.world_from_camera, scene.world_from_camera);
  const auto report = BundleAdjust(&problem, BundleOptions());
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_LT(report->final_cost, 0.05 * report->initial_cost);
  // Noise-limited (the optimum found from the true poses is within 0.01 mm of this one):
  // cameras within 6 mm on average (from 2 cm), reprojection rms near 0.5 * sqrt(2) px.
  EXPECT_LT(MeanPoseError(problem.world_from_camera, scene.world_from_camera),
            0.3 * initial_pose_error);
  EXPECT_LT(MeanPoseError(problem.world_from_camera, scene.world_from_camera), 0.006);
  double sum_squared_px = 0;
  for (const double e : report->reprojection_error_px) sum_squared_px += e * e;
  const double rms_px = std::sqrt(sum_squared_px / report->reprojection_error_px.size());
  EXPECT_GT(rms_px, 0.4);
  EXPECT_LT(rms_px, 0.8);
}

TEST(BundleAdjust, RejectsBadIndicesAndSizes) {
  std::mt19937 rng(1);
  BundleScene scene = MakeBundleScene(3, 10, 0, &rng);
  BundleAdjustmentProblem bad_point = scene.problem;
  bad_point.observations[4].point = 10;
  absl::Status status = BundleAdjust(&bad_point, BundleOptions()).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("observation 4"), absl::string_view::npos) << status;

  BundleAdjustmentProblem bad_pose = scene.problem;
  bad_pose.observations[7].pose = -1;
  status = BundleAdjust(&bad_pose, BundleOptions()).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("observation 7"), absl::string_view::npos) << status;

  BundleAdjustmentProblem bad_sizes = scene.problem;
  bad_sizes.pose_fixed.pop_back();
  EXPECT_EQ(BundleAdjust(&bad_sizes, BundleOptions()).status().code(),
            absl::StatusCode::kInvalidArgument);
}

// ---- OptimizePoseGraph ----

// Poses on a circle of radius 5 m, each yawed to face along the circle.
std::vector<Rigid3d> CirclePoses(int count) {
  std::vector<Rigid3d> poses;
  for (int k = 0; k < count; ++k) {
    const double angle = 2 * M_PI * k / count;
    poses.push_back(MakePose(angle / kDegToRad, {0, 0, 1},
                             {5 * std::cos(angle), 5 * std::sin(angle), 0.2 * std::sin(angle)}));
  }
  return poses;
}

PoseGraphEdge MakeEdge(int i, int j, const Rigid3d& i_from_j, double weight = 1.0) {
  PoseGraphEdge edge;
  edge.i = i;
  edge.j = j;
  edge.i_from_j = i_from_j;
  edge.translation_weight = 100 * weight;  // 1 cm
  edge.rotation_weight = 573 * weight;     // 0.1 degree
  return edge;
}

Rigid3d Relative(const Rigid3d& world_from_i, const Rigid3d& world_from_j) {
  return world_from_i.Inverse() * world_from_j;
}

TEST(OptimizePoseGraph, LoopClosureRemovesDrift) {
  constexpr int kNodes = 20;
  const std::vector<Rigid3d> truth = CirclePoses(kNodes);
  // Odometry with a systematic drift: every step 2 cm too long sideways and 0.5 degrees of
  // extra yaw and roll; the loop edge (last node to the first) is exact and trusted more.
  const Rigid3d drift = MakePose(0.5, {0, 0.3, 1}, {0.01, 0.02, 0});
  std::vector<PoseGraphEdge> edges;
  std::vector<Rigid3d> nodes = {truth[0]};
  for (int k = 0; k + 1 < kNodes; ++k) {
    const Rigid3d measured = Relative(truth[k], truth[k + 1]) * drift;
    edges.push_back(MakeEdge(k, k + 1, measured));
    nodes.push_back(nodes.back() * measured);  // dead reckoning
  }
  edges.push_back(MakeEdge(kNodes - 1, 0, Relative(truth[kNodes - 1], truth[0]), 10));
  const double end_error_before = TranslationDistance(nodes.back(), truth.back());
  const double end_angle_before = RotationDistanceDeg(nodes.back(), truth.back());
  ASSERT_GT(end_error_before, 0.3);

  const auto report = OptimizePoseGraph(&nodes, edges, {0}, PoseGraphOptions());
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_LT(report->final_cost, 0.1 * report->initial_cost);
  EXPECT_EQ(nodes[0].rotation.coeffs(), truth[0].rotation.coeffs());
  EXPECT_EQ(nodes[0].translation, truth[0].translation);
  EXPECT_LT(TranslationDistance(nodes.back(), truth.back()), 0.1 * end_error_before);
  EXPECT_LT(RotationDistanceDeg(nodes.back(), truth.back()), 0.1 * end_angle_before);
}

TEST(OptimizePoseGraph, ConsistentEdgesHaveZeroCost) {
  const std::vector<Rigid3d> truth = CirclePoses(12);
  std::vector<PoseGraphEdge> edges;
  for (int k = 0; k < 12; ++k) {
    const int j = (k + 1) % 12;
    edges.push_back(MakeEdge(k, j, Relative(truth[k], truth[j])));
    edges.push_back(MakeEdge(j, (k + 5) % 12, Relative(truth[j], truth[(k + 5) % 12])));
  }
  std::vector<Rigid3d> nodes = truth;
  const auto report = OptimizePoseGraph(&nodes, edges, {}, PoseGraphOptions());
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_LT(report->initial_cost, 1e-20);
  EXPECT_LT(report->final_cost, 1e-20);
  for (int k = 0; k < 12; ++k) {
    EXPECT_LT(TranslationDistance(nodes[k], truth[k]), 1e-9);
    EXPECT_LT(RotationDistanceDeg(nodes[k], truth[k]), 1e-7);
  }
}

TEST(OptimizePoseGraph, HuberLimitsAWrongLoopEdge) {
  const std::vector<Rigid3d> truth = CirclePoses(10);
  std::vector<PoseGraphEdge> edges;
  for (int k = 0; k + 1 < 10; ++k) {
    edges.push_back(MakeEdge(k, k + 1, Relative(truth[k], truth[k + 1])));
  }
  // A false loop closure, trusted less than odometry: with Huber on every edge, one wrong edge
  // among equals is indistinguishable from one broken odometry step.
  edges.push_back(MakeEdge(9, 0, MakePose(30, {0, 0, 1}, {1, 0, 0}), 0.2));
  std::vector<Rigid3d> plain = truth;
  std::vector<Rigid3d> robust = truth;
  PoseGraphOptions robust_options;
  robust_options.huber = 1.0;
  ASSERT_TRUE(OptimizePoseGraph(&plain, edges, {0}, PoseGraphOptions()).ok());
  ASSERT_TRUE(OptimizePoseGraph(&robust, edges, {0}, robust_options).ok());
  EXPECT_GT(TranslationDistance(plain[9], truth[9]), 1.0);
  EXPECT_LT(TranslationDistance(robust[9], truth[9]), 0.1);
}

TEST(OptimizePoseGraph, RejectsBadNodeIndices) {
  std::vector<Rigid3d> nodes = CirclePoses(4);
  const std::vector<PoseGraphEdge> out_of_range = {MakeEdge(0, 1, Rigid3d()),
                                                   MakeEdge(2, 4, Rigid3d())};
  absl::Status status = OptimizePoseGraph(&nodes, out_of_range, {}, {}).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("edge 1"), absl::string_view::npos) << status;
  EXPECT_EQ(OptimizePoseGraph(&nodes, {MakeEdge(1, 1, Rigid3d())}, {}, {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(OptimizePoseGraph(&nodes, {MakeEdge(0, 1, Rigid3d())}, {7}, {}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

// Poses 0-1 share a point with the fixed pose 2; poses 3-4 (keyframes 7 and 5) share points
// only with each other, so they could slide together, and the older one is held. Pose 5 sees
// nothing and is held too.
TEST(HoldUnanchoredGroups, HoldsTheOldestPoseOfEachGroupWithoutAFixedPose) {
  BundleAdjustmentProblem problem;
  problem.world_from_camera.assign(6, Rigid3d::Identity());
  problem.pose_fixed = {false, false, true, false, false, false};
  problem.points_world.assign(3, Eigen::Vector3d(0, 0, 1));
  auto observe = [&](int pose, int point) { problem.observations.push_back({pose, point, {}}); };
  observe(0, 0);
  observe(1, 0);
  observe(1, 1);
  observe(2, 1);
  observe(3, 2);
  observe(4, 2);
  HoldUnanchoredGroups({10, 11, 1, 7, 5, 12}, &problem);
  EXPECT_THAT(problem.pose_fixed, ::testing::ElementsAre(false, false, true, false, true, true));
}

}  // namespace
}  // namespace a3d::slam

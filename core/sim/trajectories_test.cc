#include "core/sim/trajectories.h"

#include <algorithm>

#include <Eigen/Geometry>

#include "core/geometry/rigid3.h"
#include "core/sim/scene.h"
#include "core/sim/scene_builder.h"
#include "core/sim/sim_config.h"
#include "gtest/gtest.h"

namespace a3d::sim {
namespace {

// Three parallel aisles 2.5 m apart, 17 m long, as in the `paper` preset's shop.
SimScene ThreeAisles() {
  SimScene scene;
  for (const float y : {1.5f, 4.0f, 6.5f}) {
    scene.aisle_paths.push_back({Eigen::Vector2f(1.5f, y), Eigen::Vector2f(18.5f, y)});
  }
  return scene;
}

// The scan path is what SLAM has to follow: between two 100 Hz samples the camera may move
// no faster than the walking speed (plus the head bob) and turn no faster than the sweep and
// the turns allow. A jump (the path once went back 2.5 m in one sample when it entered the
// next aisle) is a teleport no tracker can follow and no real scan has.
TEST(MakeScanPath, NeverJumpsBetweenSamples) {
  ScanPathOptions options;
  options.passes = 3;
  const absl::StatusOr<PoseTrack> path = MakeScanPath(ThreeAisles(), options);
  ASSERT_TRUE(path.ok()) << path.status();
  const std::vector<TimedPose>& samples = path->samples();
  ASSERT_GT(samples.size(), 1000u);
  double max_speed_m_s = 0, max_turn_deg_s = 0;
  for (size_t i = 1; i < samples.size(); ++i) {
    const double dt_s = 1e-9 * static_cast<double>(samples[i].timestamp_ns - samples[i - 1].timestamp_ns);
    ASSERT_GT(dt_s, 0) << "timestamps must increase at sample " << i;
    max_speed_m_s = std::max(max_speed_m_s,
                             TranslationDistance(samples[i].world_from_camera, samples[i - 1].world_from_camera) / dt_s);
    max_turn_deg_s = std::max(max_turn_deg_s,
                              RotationDistanceDeg(samples[i].world_from_camera, samples[i - 1].world_from_camera) / dt_s);
  }
  // A smooth step peaks at 1.5x its mean speed; the bob adds 0.17 m/s at most.
  EXPECT_LT(max_speed_m_s, 1.5 * options.speed_m_s + 0.2);
  EXPECT_LT(max_turn_deg_s, 3 * options.turn_rate_deg_s);
  // Every aisle is visited: the path reaches each aisle's line.
  for (const float y : {1.5f, 4.0f, 6.5f}) {
    const bool visited = std::any_of(samples.begin(), samples.end(), [&](const TimedPose& s) {
      return std::abs(s.world_from_camera.translation.y() - y) < 0.01 && s.world_from_camera.translation.x() > 10;
    });
    EXPECT_TRUE(visited) << "aisle at y=" << y;
  }
}

// The glasses' head path: a target on the opposite shelf from the same standing point once
// made the head turn 180 degrees between two 100 Hz samples (3400 deg/s in the video), which
// no person does and whose frames are one smear. Turns now take at least 2 x angle / rate.
TEST(MakeParticipantPlan, TurnsTheHeadNoFasterThanAPerson) {
  const absl::StatusOr<SimConfig> config = PresetConfig("small", 1);
  ASSERT_TRUE(config.ok()) << config.status();
  const absl::StatusOr<SimScene> scene = BuildShopScene(config->shop);
  ASSERT_TRUE(scene.ok()) << scene.status();
  for (uint32_t seed = 1000; seed < 1010; ++seed) {
    ParticipantOptions options = config->etg.participant;
    options.seed = seed;
    const absl::StatusOr<ParticipantPlan> plan = MakeParticipantPlan(*scene, options);
    ASSERT_TRUE(plan.ok()) << plan.status();
    const std::vector<TimedPose>& samples = plan->head.samples();
    double max_turn_deg_s = 0;
    for (size_t i = 1; i < samples.size(); ++i) {
      const double dt_s = 1e-9 * static_cast<double>(samples[i].timestamp_ns - samples[i - 1].timestamp_ns);
      if (dt_s <= 0) continue;
      max_turn_deg_s = std::max(max_turn_deg_s,
                                RotationDistanceDeg(samples[i].world_from_camera, samples[i - 1].world_from_camera) / dt_s);
    }
    // The smoothstep peaks at 1.5x the mean; walking while looking at a fixed point adds a little.
    EXPECT_LT(max_turn_deg_s, 2 * options.head_turn_deg_s) << "seed " << seed;
  }
}

// A participant changing aisles once walked a straight line to the next product, through
// the shelves between the aisles, and the video showed the inside of the packages for
// seconds. Every head position must lie on an aisle's walkway line or on the cross
// walkways beyond the shelf ends.
TEST(MakeParticipantPlan, WalksAroundTheShelvesNotThroughThem) {
  const absl::StatusOr<SimConfig> config = PresetConfig("paper", 1);
  ASSERT_TRUE(config.ok()) << config.status();
  const absl::StatusOr<SimScene> scene = BuildShopScene(config->shop);
  ASSERT_TRUE(scene.ok()) << scene.status();
  ASSERT_GE(scene->aisle_paths.size(), 2u);
  const double x_lo = scene->aisle_paths.front().front().x(), x_hi = scene->aisle_paths.front().back().x();
  int aisle_changes = 0;
  for (uint32_t seed = 1000; seed < 1005; ++seed) {
    ParticipantOptions options = config->etg.participant;
    options.seed = seed;
    const absl::StatusOr<ParticipantPlan> plan = MakeParticipantPlan(*scene, options);
    ASSERT_TRUE(plan.ok()) << plan.status();
    double previous_y = plan->head.samples().front().world_from_camera.translation.y();
    for (const TimedPose& sample : plan->head.samples()) {
      const Eigen::Vector3d& eye = sample.world_from_camera.translation;
      const bool on_an_aisle = std::any_of(scene->aisle_paths.begin(), scene->aisle_paths.end(),
                                           [&](const auto& aisle) { return std::abs(eye.y() - aisle.front().y()) < 1e-3; });
      const bool beyond_the_shelves = eye.x() <= x_lo + 1e-3 || eye.x() >= x_hi - 1e-3;
      ASSERT_TRUE(on_an_aisle || beyond_the_shelves)
          << "seed " << seed << ": the head is at (" << eye.x() << ", " << eye.y() << "), between two aisles at t "
          << sample.timestamp_ns << " ns";
      if (std::abs(eye.y() - previous_y) > 1.0) ++aisle_changes, previous_y = eye.y();
    }
  }
  EXPECT_GT(aisle_changes, 0) << "no participant changed aisles: the test would not see a crossing";
}

}  // namespace
}  // namespace a3d::sim

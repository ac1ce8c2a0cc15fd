#include "core/sim/trajectories.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <random>

#include "absl/strings/str_cat.h"
#include "core/util/status.h"

namespace a3d::sim {
namespace {

constexpr int64_t kSampleStepNs = 10'000'000;  // 100 Hz pose samples

// Smooth 0 -> 1 blend (smoothstep) so turns have no velocity jumps.
double Smooth(double t) {
  t = std::clamp(t, 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

}  // namespace

Rigid3d LookAt(const Eigen::Vector3d& eye_world, const Eigen::Vector3d& target_world) {
  const Eigen::Vector3d forward = (target_world - eye_world).normalized();
  Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitZ());
  if (right.norm() < 1e-9) right = Eigen::Vector3d::UnitX();  // looking straight up/down
  right.normalize();
  const Eigen::Vector3d down = forward.cross(right);
  Eigen::Matrix3d rotation;
  rotation << right, down, forward;  // columns: camera axes in world
  return Rigid3d(Eigen::Quaterniond(rotation), eye_world);
}

Rigid3d PoseTrack::Pose(int64_t timestamp_ns) const {
  if (samples_.empty()) return Rigid3d();
  if (timestamp_ns <= samples_.front().timestamp_ns) return samples_.front().world_from_camera;
  if (timestamp_ns >= samples_.back().timestamp_ns) return samples_.back().world_from_camera;
  const auto after = std::upper_bound(samples_.begin(), samples_.end(), timestamp_ns,
                                      [](int64_t t, const TimedPose& p) { return t < p.timestamp_ns; });
  const auto before = after - 1;
  const double fraction = static_cast<double>(timestamp_ns - before->timestamp_ns) /
                          static_cast<double>(after->timestamp_ns - before->timestamp_ns);
  return Interpolate(before->world_from_camera, after->world_from_camera, fraction);
}

Eigen::Vector3d RoiCentre(const SimRoi& roi) {
  Eigen::Vector3f sum = Eigen::Vector3f::Zero();
  for (const Eigen::Vector3f& corner : roi.corners_world) sum += corner;
  return (sum / 4).cast<double>();
}

absl::Status ScanPathOptions::Validate() const {
  if (!(speed_m_s > 0)) return absl::InvalidArgumentError("scan 'speed_m_s' must be > 0");
  if (!(height_m > 0)) return absl::InvalidArgumentError("scan 'height_m' must be > 0");
  if (!(sweep_period_s > 0)) return absl::InvalidArgumentError("scan 'sweep_period_s' must be > 0");
  if (!(turn_rate_deg_s > 0)) return absl::InvalidArgumentError("scan 'turn_rate_deg_s' must be > 0");
  if (passes < 1) return absl::InvalidArgumentError("scan 'passes' must be >= 1");
  return absl::OkStatus();
}

namespace {

// The scanner's gaze as an offset from the eye: horizontal (xy) and height (z, world).
struct LookOffset {
  Eigen::Vector2d xy;
  double z;
};

// Appends poses while the scanner walks from `from` to `to` and its look offset turns from
// `look_from` to `look_to` (angle, length and height interpolated with a smooth step).
// Returns the new time. Walking and turning take whichever is longer at `speed_m_s` and
// `turn_rate_deg_s`, so the camera never turns faster than a person would.
int64_t AppendMove(const Eigen::Vector2d& from, const Eigen::Vector2d& to, const LookOffset& look_from,
                   const LookOffset& look_to, const ScanPathOptions& options, int64_t t,
                   std::vector<TimedPose>* samples) {
  const double angle_from = std::atan2(look_from.xy.y(), look_from.xy.x());
  double turn = std::atan2(look_to.xy.y(), look_to.xy.x()) - angle_from;
  while (turn > M_PI) turn -= 2 * M_PI;
  while (turn < -M_PI) turn += 2 * M_PI;
  const double seconds = std::max((to - from).norm() / options.speed_m_s,
                                  std::abs(turn) * 180 / M_PI / options.turn_rate_deg_s);
  const int steps = std::max(1, static_cast<int>(seconds / (kSampleStepNs * 1e-9)));
  for (int i = 1; i <= steps; ++i) {
    t += kSampleStepNs;
    const double u = static_cast<double>(i) / steps, smooth = u * u * (3 - 2 * u);
    const Eigen::Vector2d p = from + smooth * (to - from);
    const double angle = angle_from + smooth * turn;
    const double length = look_from.xy.norm() + smooth * (look_to.xy.norm() - look_from.xy.norm());
    const double bob = 0.015 * std::sin(2 * M_PI * 1.8 * (t - options.start_ns) * 1e-9);
    const Eigen::Vector3d eye(p.x(), p.y(), options.height_m + bob);
    const Eigen::Vector3d target(p.x() + length * std::cos(angle), p.y() + length * std::sin(angle),
                                 look_from.z + smooth * (look_to.z - look_from.z));
    samples->push_back({t, LookAt(eye, target)});
  }
  return t;
}

}  // namespace

absl::StatusOr<PoseTrack> MakeScanPath(const SimScene& scene, const ScanPathOptions& options) {
  A3D_RETURN_IF_ERROR(options.Validate());
  if (scene.aisle_paths.empty()) return absl::InvalidArgumentError("scene has no aisles to scan");
  std::vector<TimedPose> samples;
  int64_t t = options.start_ns;
  double sweep_phase = 0;
  // Look at one shelf row, then the other, slightly ahead in walking direction.
  auto sweep_look = [&](const Eigen::Vector2d& heading, const Eigen::Vector2d& left) {
    return LookOffset{0.5 * heading + 1.0 * std::sin(sweep_phase) * left,
                      options.height_m - 0.35 + 0.25 * std::cos(sweep_phase * 0.7)};
  };
  std::optional<Eigen::Vector2d> position;
  LookOffset look{};
  for (const auto& aisle : scene.aisle_paths) {
    Eigen::Vector2d a = aisle.front().cast<double>(), b = aisle.back().cast<double>();
    // Start each aisle at the end nearer to where the scanner stands.
    if (position && (b - *position).norm() < (a - *position).norm()) std::swap(a, b);
    const double length = (b - a).norm();
    const Eigen::Vector2d along = (b - a) / length, left(-along.y(), along.x());
    if (position) {
      // Walk around the shelf ends to the next aisle, looking where the scanner goes, then
      // turn into the aisle: no jumps, so a tracker can follow the whole scan.
      const Eigen::Vector2d direction = (a - *position).normalized();
      const LookOffset ahead{1.0 * direction, options.height_m - 0.35};
      t = AppendMove(*position, *position, look, ahead, options, t, &samples);
      t = AppendMove(*position, a, ahead, ahead, options, t, &samples);
      t = AppendMove(a, a, ahead, sweep_look(along, left), options, t, &samples);
      // The scanner now stands at the aisle's start: without this the first pass walked
      // from the previous aisle again, and the path jumped back 2.5 m in one sample.
      position = a;
      look = sweep_look(along, left);
    }
    for (int pass = 0; pass < options.passes; ++pass) {
      const bool forward = pass % 2 == 0;
      const Eigen::Vector2d heading = forward ? along : -along;
      const Eigen::Vector2d start = forward ? a : b;
      if (position) {
        // Turn around at the end of the aisle.
        t = AppendMove(*position, start, look, sweep_look(heading, left), options, t, &samples);
        t += kSampleStepNs;
      }
      const int steps = static_cast<int>(length / options.speed_m_s / (kSampleStepNs * 1e-9));
      for (int i = 0; i <= steps; ++i, t += kSampleStepNs) {
        const double s = forward ? double(i) / steps : 1.0 - double(i) / steps;
        const Eigen::Vector2d p = a + s * (b - a);
        sweep_phase += 2 * M_PI * (kSampleStepNs * 1e-9) / options.sweep_period_s;
        look = sweep_look(heading, left);
        const double bob = 0.015 * std::sin(2 * M_PI * 1.8 * (t - options.start_ns) * 1e-9);
        const Eigen::Vector3d eye(p.x(), p.y(), options.height_m + bob);
        samples.push_back({t, LookAt(eye, Eigen::Vector3d(p.x() + look.xy.x(), p.y() + look.xy.y(), look.z))});
        position = p;
      }
      t -= kSampleStepNs;  // the loop stepped past the last sample
    }
  }
  return PoseTrack(std::move(samples));
}

absl::Status ParticipantOptions::Validate() const {
  if (targets < 1) return absl::InvalidArgumentError("participant 'targets' must be >= 1");
  if (distractors_per_target < 0) return absl::InvalidArgumentError("participant 'distractors_per_target' must be >= 0");
  if (!(walk_speed_m_s > 0)) return absl::InvalidArgumentError("participant 'walk_speed_m_s' must be > 0");
  if (!(dwell_s > 0)) return absl::InvalidArgumentError("participant 'dwell_s' must be > 0");
  if (!(eye_height_m > 0)) return absl::InvalidArgumentError("participant 'eye_height_m' must be > 0");
  if (!(head_turn_deg_s > 0)) return absl::InvalidArgumentError("participant 'head_turn_deg_s' must be > 0");
  return absl::OkStatus();
}

namespace {

// Where on the aisle centre line the participant stands to look at `roi`.
Eigen::Vector2d StandingPoint(const SimScene& scene, const SimRoi& roi) {
  const Eigen::Vector3d centre = RoiCentre(roi);
  const auto* best = &scene.aisle_paths.front();
  double best_distance = 1e9;
  for (const auto& aisle : scene.aisle_paths) {
    const double distance = std::abs(aisle.front().y() - centre.y());
    if (distance < best_distance) best_distance = distance, best = &aisle;
  }
  return {centre.x() - 0.3, best->front().y()};
}

// Up to `count` other packages within 1.5 m of `roi` (along the shelves), in random order:
// what a searching participant glances at on the way to the product.
std::vector<const SimRoi*> NearbyRois(const SimScene& scene, const SimRoi& roi, int count, std::mt19937& rng) {
  const Eigen::Vector3d centre = RoiCentre(roi);
  std::vector<const SimRoi*> nearby;
  for (const SimRoi& other : scene.rois) {
    if (other.id != roi.id && (RoiCentre(other) - centre).norm() < 1.5) nearby.push_back(&other);
  }
  std::shuffle(nearby.begin(), nearby.end(), rng);
  if (nearby.size() > static_cast<size_t>(count)) nearby.resize(count);
  return nearby;
}

// Yaw (about +z, from +x) and pitch (up from the horizontal) of a direction, radians.
Eigen::Vector2d YawPitch(const Eigen::Vector3d& direction) {
  return {std::atan2(direction.y(), direction.x()), std::atan2(direction.z(), direction.head<2>().norm())};
}

Eigen::Vector3d DirectionOf(const Eigen::Vector2d& yaw_pitch) {
  return {std::cos(yaw_pitch.y()) * std::cos(yaw_pitch.x()), std::cos(yaw_pitch.y()) * std::sin(yaw_pitch.x()),
          std::sin(yaw_pitch.y())};
}

// Appends 100 Hz head samples walking from `from` to `to` while the head turns from looking
// at `look_from` to looking at `look_to` (in the first half of the walk). The turn blends
// yaw and pitch (the shorter way round), not the two look points: a straight line between
// points on opposite shelves passes next to the eye and flipped the head 180 degrees between
// two samples. The walk lasts long enough for the head to turn at no more than
// `head_turn_deg_s` on average.
int64_t Walk(const Eigen::Vector2d& from, const Eigen::Vector2d& to, const Eigen::Vector3d& look_from,
             const Eigen::Vector3d& look_to, double speed, double head_turn_deg_s, double height, int64_t t,
             std::vector<TimedPose>* samples) {
  const double distance = (to - from).norm();
  const Eigen::Vector3d eye_from(from.x(), from.y(), height), eye_to(to.x(), to.y(), height);
  const Eigen::Vector2d start = YawPitch(look_from - eye_from);
  Eigen::Vector2d turn = YawPitch(look_to - eye_to) - start;
  turn.x() = std::remainder(turn.x(), 2 * M_PI);  // the shorter way round
  const double turn_deg = turn.norm() * 180 / M_PI;
  const double duration_s = std::max(distance / speed, 2 * turn_deg / head_turn_deg_s);
  const int steps = std::max(1, static_cast<int>(duration_s / (kSampleStepNs * 1e-9)));
  for (int i = 0; i < steps; ++i, t += kSampleStepNs) {
    const double s = Smooth(double(i) / steps);
    const Eigen::Vector2d p = from + s * (to - from);
    const double bob = 0.02 * std::sin(2 * M_PI * 1.9 * i * kSampleStepNs * 1e-9);
    const Eigen::Vector3d eye(p.x(), p.y(), height + bob);
    const double blend = Smooth(std::min(1.0, 2.0 * i / steps));
    // Aimed at look_to from where the walk has got to, so once turned the head stays on it.
    Eigen::Vector2d remaining = YawPitch(look_to - eye) - start;
    remaining.x() = std::remainder(remaining.x(), 2 * M_PI);
    samples->push_back({t, LookAt(eye, eye + DirectionOf(start + blend * remaining))});
  }
  return t;
}

// The waypoints of a person's walk from `from` to `to` (both on aisle centre lines): straight
// along one aisle; from one aisle to another, along the first to the end that makes the walk
// shorter, across, and along the second. A straight line between two aisles ran through the
// shelves between them, and the glasses' video showed the inside of the packages.
std::vector<Eigen::Vector2d> WalkwayRoute(const SimScene& scene, const Eigen::Vector2d& from, const Eigen::Vector2d& to) {
  if (std::abs(from.y() - to.y()) < 1e-3) return {to};
  const auto& aisle = scene.aisle_paths.front();
  const double x_lo = std::min(aisle.front().x(), aisle.back().x()), x_hi = std::max(aisle.front().x(), aisle.back().x());
  const auto length_via = [&](double x_end) { return std::abs(from.x() - x_end) + std::abs(to.x() - x_end); };
  const double x_end = length_via(x_lo) <= length_via(x_hi) ? x_lo : x_hi;
  std::vector<Eigen::Vector2d> route;
  if (std::abs(from.x() - x_end) > 1e-3) route.emplace_back(x_end, from.y());
  route.emplace_back(x_end, to.y());
  if (std::abs(to.x() - x_end) > 1e-3) route.push_back(to);
  return route;
}

}  // namespace

absl::StatusOr<ParticipantPlan> MakeParticipantPlan(const SimScene& scene, const ParticipantOptions& options) {
  A3D_RETURN_IF_ERROR(options.Validate());
  if (scene.rois.size() < static_cast<size_t>(options.targets)) {
    return absl::InvalidArgumentError(absl::StrCat("participant wants ", options.targets, " targets but the scene has ",
                                                   scene.rois.size(), " ROIs"));
  }
  std::mt19937 rng(options.seed);
  std::vector<int> order(scene.rois.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::shuffle(order.begin(), order.end(), rng);
  std::vector<const SimRoi*> searched;
  for (int i = 0; i < options.targets; ++i) searched.push_back(&scene.rois[order[i]]);
  std::sort(searched.begin(), searched.end(), [](const SimRoi* a, const SimRoi* b) { return RoiCentre(*a).x() < RoiCentre(*b).x(); });

  ParticipantPlan plan;
  std::vector<TimedPose> samples;
  int64_t t = options.start_ns;
  Eigen::Vector2d position = scene.aisle_paths.front().front().cast<double>();
  Eigen::Vector3d looking_at(position.x() + 2.0, position.y(), options.eye_height_m - 0.3);
  std::uniform_real_distribution<double> jitter(-0.05, 0.05);
  for (const SimRoi* roi : searched) {
    const Eigen::Vector2d stand = StandingPoint(scene, *roi);
    const Eigen::Vector3d centre = RoiCentre(*roi);
    // On the way: glance at packages near the path (distractors), then the target.
    for (const SimRoi* other : NearbyRois(scene, *roi, options.distractors_per_target, rng)) {
      plan.targets.push_back({RoiCentre(*other) + Eigen::Vector3d(jitter(rng), 0, jitter(rng)), t, -1});
    }
    // Around the shelves, looking ahead where the walk goes, then to the product on the last leg.
    const std::vector<Eigen::Vector2d> route = WalkwayRoute(scene, position, stand);
    for (size_t leg = 0; leg + 1 < route.size(); ++leg) {
      const Eigen::Vector2d heading = (route[leg] - position).normalized();
      const Eigen::Vector3d ahead(route[leg].x() + 2.0 * heading.x(), route[leg].y() + 2.0 * heading.y(),
                                  options.eye_height_m - 0.3);
      t = Walk(position, route[leg], looking_at, ahead, options.walk_speed_m_s, options.head_turn_deg_s,
               options.eye_height_m, t, &samples);
      position = route[leg];
      looking_at = ahead;
    }
    const int64_t walk_start = t;
    t = Walk(position, stand, looking_at, centre, options.walk_speed_m_s, options.head_turn_deg_s, options.eye_height_m, t,
             &samples);
    plan.targets.push_back({centre, walk_start + (t - walk_start) / 2, roi->id});
    t = Walk(stand, stand + Eigen::Vector2d(0.05, 0), centre, centre, 0.05 / options.dwell_s, options.head_turn_deg_s,
             options.eye_height_m, t, &samples);
    position = stand + Eigen::Vector2d(0.05, 0);
    looking_at = centre;
    plan.searched_roi_ids.push_back(roi->id);
  }
  samples.push_back({t, samples.back().world_from_camera});
  plan.head = PoseTrack(std::move(samples));
  return plan;
}

}  // namespace a3d::sim

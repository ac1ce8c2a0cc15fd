#include "core/scan/association.h"

#include "gtest/gtest.h"

namespace a3d {
namespace {

constexpr int64_t kMs = 1'000'000;

std::vector<TimedFile> Files(std::string_view prefix, const std::vector<int64_t>& times_ns) {
  std::vector<TimedFile> files;
  for (size_t i = 0; i < times_ns.size(); ++i) {
    files.push_back({times_ns[i], std::string(prefix) + std::to_string(i)});
  }
  return files;
}

TEST(AssociateNearestTest, PairsWithinToleranceAndReportsOffsets) {
  const auto rgb = Files("rgb", {0, 33 * kMs, 66 * kMs, 100 * kMs});
  // depth 0: +5 ms; depth 1: -4 ms of rgb 1; depth 2: +25 ms from rgb 2 (too far); none
  // near rgb 3 except depth 2 at 91 ms (9 ms before).
  const auto depth = Files("depth", {5 * kMs, 29 * kMs, 91 * kMs});
  const std::vector<RgbdFrame> frames = AssociateNearest(rgb, depth, 20 * kMs);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(frames[0].rgb_index, 0);
  EXPECT_EQ(frames[0].depth_index, 0);
  EXPECT_EQ(frames[0].depth_offset_ns, 5 * kMs);
  EXPECT_EQ(frames[0].depth_path, "depth0");
  EXPECT_EQ(frames[1].rgb_index, 1);
  EXPECT_EQ(frames[1].depth_index, 1);
  EXPECT_EQ(frames[1].depth_offset_ns, -4 * kMs);
  EXPECT_EQ(frames[2].rgb_index, 3);
  EXPECT_EQ(frames[2].depth_index, 2);
  EXPECT_EQ(frames[2].timestamp_ns, 100 * kMs);
  EXPECT_EQ(frames[2].depth_offset_ns, -9 * kMs);
  EXPECT_EQ(CountUnusedDepth(frames, depth.size()), 0);
}

TEST(AssociateNearestTest, ToleranceIsInclusive) {
  const auto rgb = Files("rgb", {0, 100 * kMs});
  const auto depth = Files("depth", {20 * kMs, 120 * kMs + 1});
  const std::vector<RgbdFrame> frames = AssociateNearest(rgb, depth, 20 * kMs);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(frames[0].rgb_index, 0);
  EXPECT_EQ(CountUnusedDepth(frames, depth.size()), 1);
}

TEST(AssociateNearestTest, TieGoesToTheEarlierDepth) {
  const auto frames =
      AssociateNearest(Files("rgb", {10 * kMs}), Files("depth", {5 * kMs, 15 * kMs}), 20 * kMs);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(frames[0].depth_index, 0);
}

TEST(AssociateNearestTest, ADepthImageMayServeSeveralColourImages) {
  // A dropped depth frame: rgb 1 and rgb 2 are both nearest to depth 1.
  const auto rgb = Files("rgb", {0, 33 * kMs, 50 * kMs});
  const auto depth = Files("depth", {1 * kMs, 40 * kMs});
  const std::vector<RgbdFrame> frames = AssociateNearest(rgb, depth, 20 * kMs);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(frames[1].depth_index, 1);
  EXPECT_EQ(frames[2].depth_index, 1);
}

TEST(AssociateNearestTest, EmptyInputsGiveNoFrames) {
  EXPECT_TRUE(AssociateNearest(Files("rgb", {0}), {}, 20 * kMs).empty());
  EXPECT_TRUE(AssociateNearest({}, Files("depth", {0}), 20 * kMs).empty());
  EXPECT_EQ(CountUnusedDepth({}, 4), 4);
}

}  // namespace
}  // namespace a3d

namespace a3d {
namespace {

TEST(PosesOfFramesTest, NearestPoseWithinToleranceInAnyOrder) {
  std::vector<RgbdFrame> frames(4);
  for (int i = 0; i < 4; ++i) frames[i].timestamp_ns = 1'000'000'000LL + i * 33'000'000LL;
  auto at = [](int64_t t, double x) { return TimedPose{t, Rigid3d(Eigen::Quaterniond::Identity(), {x, 0, 0})}; };
  // Unsorted; frame 1 (1033 ms) has poses 3 ms before and 5 ms after it, frame 2 (1066 ms)
  // a tie 4 ms either side (the earlier wins), frame 3 (1099 ms) none within 10 ms.
  const std::vector<TimedPose> trajectory = {at(1'038'000'000, 2), at(1'000'000'000, 0), at(1'030'000'000, 1),
                                             at(1'070'000'000, 4), at(1'062'000'000, 3), at(1'111'000'000, 9)};
  const std::vector<std::optional<Rigid3d>> poses = PosesOfFrames(frames, trajectory, 10'000'000);
  ASSERT_EQ(poses.size(), 4u);
  ASSERT_TRUE(poses[0] && poses[1] && poses[2]);
  EXPECT_EQ(poses[0]->translation.x(), 0);
  EXPECT_EQ(poses[1]->translation.x(), 1);
  EXPECT_EQ(poses[2]->translation.x(), 3);
  EXPECT_FALSE(poses[3]) << "the nearest pose is 12 ms away";
  EXPECT_TRUE(PosesOfFrames(frames, {}, 10'000'000)[0] == std::nullopt);
}

}  // namespace
}  // namespace a3d

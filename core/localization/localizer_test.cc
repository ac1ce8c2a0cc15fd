// The localizer on the builder's revisit scan: every colour frame is localized in the model
// built from the same scan, with tracking and with a full search per frame (the paper's
// method), and the poses must agree with the builder's; a blank frame is lost, not given an
// invented pose, and bad input is refused by name. The fisheye PnP itself is tested in
// core/slam/pnp_test.cc.

#include "core/localization/localizer.h"
#include "core/localization/sequence_localizer.h"

#include <algorithm>
#include <iostream>
#include <map>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/slam/model_builder.h"
#include "core/slam/revisit_scan_testing.h"
#include "tests/support/test_support.h"

namespace a3d::localization {
namespace {

struct Localized {
  int frames = 0;
  int localized = 0;
  int tracked = 0;
  int relocalized = 0;
  int guided = 0;  // relocalized by the guided search
  int searches = 0;  // frames on which a full search ran
  std::vector<double> position_error_m;  // against the builder's pose of the same frame
};

Localized LocalizeScan(const RgbdScan& scan, const slam::Model& model, const LocalizerOptions& options) {
  Localized out;
  std::map<int64_t, Rigid3d> built;
  for (const TimedPose& pose : model.trajectory) built[pose.timestamp_ns] = pose.world_from_camera;
  absl::StatusOr<std::unique_ptr<Localizer>> localizer = Localizer::Create(&model, scan.camera, options);
  EXPECT_TRUE(localizer.ok()) << localizer.status();
  if (!localizer.ok()) return out;
  for (const RgbdFrame& frame : scan.frames) {
    absl::StatusOr<features::GrayImage> image = features::ReadGrayImage(scan.root / frame.rgb_path);
    EXPECT_TRUE(image.ok()) << image.status();
    if (!image.ok()) return out;
    absl::StatusOr<FrameLocalization> result = (*localizer)->Localize(*image, frame.timestamp_ns);
    EXPECT_TRUE(result.ok()) << result.status();
    if (!result.ok()) return out;
    ++out.frames;
    out.searches += result->searched;
    if (result->status == FrameStatus::kLost) continue;
    ++out.localized;
    out.tracked += result->status == FrameStatus::kTracked;
    out.relocalized += result->status == FrameStatus::kRelocalized;
    out.guided += result->guided;
    if (auto it = built.find(frame.timestamp_ns); it != built.end()) {
      out.position_error_m.push_back((it->second.translation - result->world_from_camera.translation).norm());
    }
  }
  std::cout << "localized " << out.localized << " of " << out.frames << " frames, " << out.tracked << " tracked\n";
  return out;
}

double Median(std::vector<double> values) {
  if (values.empty()) return 1e9;
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

class LocalizerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    temp_ = new testing::TempDir();
    absl::StatusOr<RgbdScan> scan = slam::GenerateRevisitScan(temp_->path() / "sim");
    ASSERT_TRUE(scan.ok()) << scan.status();
    scan_ = new RgbdScan(*std::move(scan));
    slam::ModelBuilderOptions options;
    options.vocabulary_training_keyframes = 10;
    options.loop_min_keyframe_gap = 10;
    absl::StatusOr<slam::Model> model = slam::BuildModel(*scan_, options, {});
    ASSERT_TRUE(model.ok()) << model.status();
    model_ = new slam::Model(*std::move(model));
  }
  static void TearDownTestSuite() {
    delete model_;
    delete scan_;
    delete temp_;
  }
  static testing::TempDir* temp_;
  static RgbdScan* scan_;
  static slam::Model* model_;
};
testing::TempDir* LocalizerTest::temp_ = nullptr;
RgbdScan* LocalizerTest::scan_ = nullptr;
slam::Model* LocalizerTest::model_ = nullptr;

TEST_F(LocalizerTest, TracksNearlyEveryFrameWhereTheModelPutsIt) {
  ASSERT_NE(model_, nullptr);
  const Localized result = LocalizeScan(*scan_, *model_, {});
  EXPECT_EQ(result.frames, static_cast<int>(scan_->frames.size()));
  EXPECT_GE(result.localized, 0.95 * result.frames);
  EXPECT_GE(result.tracked, 0.8 * result.frames) << "most frames should need no full search";
  // Measured (this 15 Hz scan, so twice the motion per frame of a 30 Hz recording): 327 of
  // 327 localized, 288 tracked, 2.7 mm median from the builder's poses, against 1.4 mm with
  // a full search per frame. Flow from the previous frame (not the anchor) gave 7.1 mm; a
  // full search every 5 / 30 frames instead of 10 gives 1.9 / 4.8 mm with 259 / 303 tracked.
  EXPECT_LT(Median(result.position_error_m), 0.01);
  std::cout << "median position difference to the builder's poses " << Median(result.position_error_m) << " m\n";
}

TEST_F(LocalizerTest, AFullSearchPerFrameAlsoLocalizes) {
  ASSERT_NE(model_, nullptr);
  LocalizerOptions options;
  options.tracking = false;
  const Localized result = LocalizeScan(*scan_, *model_, options);
  EXPECT_EQ(result.tracked, 0);
  EXPECT_GE(result.localized, 0.9 * result.frames);
  EXPECT_LT(Median(result.position_error_m), 0.01);
  std::cout << "median position difference to the builder's poses " << Median(result.position_error_m) << " m\n";
}

// The model with a retrieval index that holds only its first keyframe.
slam::Model WithRetrievalBlindPastTheFirstKeyframe(const slam::Model& model) {
  slam::Model blind = model;
  blind.database = features::ImageDatabase();
  const int first_keyframe = model.keyframes.front().id;
  blind.database.Add(first_keyframe, *model.database.Get(first_keyframe));
  return blind;
}

// A retrieval index that only ever answers the first keyframe: past the start, every due
// search must find the place around the tracked pose (guided_search), or fail and leave the
// flow to chain on unconfirmed.
TEST_F(LocalizerTest, TheGuidedSearchFindsThePlaceWhereRetrievalCannot) {
  ASSERT_NE(model_, nullptr);
  ASSERT_NE(model_->database.Get(model_->keyframes.front().id), nullptr);
  const slam::Model blind = WithRetrievalBlindPastTheFirstKeyframe(*model_);

  LocalizerOptions no_guided;
  no_guided.guided_search = false;
  const Localized unguided = LocalizeScan(*scan_, blind, no_guided);
  EXPECT_EQ(unguided.guided, 0);
  LocalizerOptions retrieval_first;  // guided only where retrieval fails
  retrieval_first.guided_search_first = false;
  for (const LocalizerOptions& options : {LocalizerOptions(), retrieval_first}) {
    const Localized guided = LocalizeScan(*scan_, blind, options);
    std::cout << "relocalized " << guided.relocalized << " (" << guided.guided << " guided) against "
              << unguided.relocalized << " without; median " << Median(guided.position_error_m) << " m\n";
    EXPECT_GE(guided.localized, 0.95 * guided.frames);
    EXPECT_GE(guided.guided, 10) << "the due searches past the start";
    EXPECT_GE(guided.relocalized, unguided.relocalized + 10);
    EXPECT_LT(Median(guided.position_error_m), 0.01);
  }
}

// With retrieval blind and no guided search, past the start every search fails while the
// flow holds: the back-off spaces them out (3, 6, then every 10 frames) instead of searching
// every 3 frames, and the flow still localizes the scan.
TEST_F(LocalizerTest, SearchesThatKeepFailingWhileTheFlowHoldsAreSpacedOut) {
  ASSERT_NE(model_, nullptr);
  const slam::Model blind = WithRetrievalBlindPastTheFirstKeyframe(*model_);
  LocalizerOptions backoff;
  backoff.guided_search = false;
  LocalizerOptions no_backoff = backoff;
  no_backoff.search_backoff = false;
  const Localized spaced = LocalizeScan(*scan_, blind, backoff);
  const Localized every_third = LocalizeScan(*scan_, blind, no_backoff);
  std::cout << "searches " << spaced.searches << " with the back-off, " << every_third.searches << " without\n";
  EXPECT_GE(spaced.localized, 0.95 * spaced.frames);
  EXPECT_GT(every_third.searches, 0.25 * every_third.frames) << "every third frame, as good as";
  EXPECT_LT(spaced.searches, 0.5 * every_third.searches);
}

TEST_F(LocalizerTest, ABlankFrameIsLostAndTheNextRealOneIsFoundAgain) {
  ASSERT_NE(model_, nullptr);
  absl::StatusOr<std::unique_ptr<Localizer>> localizer = Localizer::Create(model_, scan_->camera, {});
  ASSERT_TRUE(localizer.ok()) << localizer.status();
  const RgbdFrame& frame = scan_->frames[10];
  absl::StatusOr<features::GrayImage> image = features::ReadGrayImage(scan_->root / frame.rgb_path);
  ASSERT_TRUE(image.ok());
  features::GrayImage blank = *image;
  std::fill(blank.pixels.begin(), blank.pixels.end(), 128);
  absl::StatusOr<FrameLocalization> lost = (*localizer)->Localize(blank, frame.timestamp_ns - 1);
  ASSERT_TRUE(lost.ok()) << lost.status();
  EXPECT_EQ(lost->status, FrameStatus::kLost);
  EXPECT_EQ(FrameStatusName(lost->status), "lost");
  absl::StatusOr<FrameLocalization> found = (*localizer)->Localize(*image, frame.timestamp_ns);
  ASSERT_TRUE(found.ok()) << found.status();
  EXPECT_EQ(found->status, FrameStatus::kRelocalized);
  EXPECT_GE(found->inliers, 25);
}

// A frame from the other end of the aisle 0.1 s after a localized one would mean the
// camera jumped metres: refused (lost). Three seconds later the same frame is accepted.
TEST_F(LocalizerTest, AJumpNoPersonCouldMakeIsRefused) {
  ASSERT_NE(model_, nullptr);
  const RgbdFrame& here = scan_->frames[5];
  const RgbdFrame* far = nullptr;
  const Eigen::Vector3d here_position = model_->trajectory[5].world_from_camera.translation;
  for (size_t i = 0; i < model_->trajectory.size(); ++i) {
    if ((model_->trajectory[i].world_from_camera.translation - here_position).norm() > 1.5) {
      far = &scan_->frames[i];
      break;
    }
  }
  ASSERT_NE(far, nullptr) << "the revisit scan walks 2.5 m";
  absl::StatusOr<features::GrayImage> here_image = features::ReadGrayImage(scan_->root / here.rgb_path);
  absl::StatusOr<features::GrayImage> far_image = features::ReadGrayImage(scan_->root / far->rgb_path);
  ASSERT_TRUE(here_image.ok() && far_image.ok());
  LocalizerOptions options;
  options.tracking = false;  // every frame a full search, so the gate decides
  absl::StatusOr<std::unique_ptr<Localizer>> localizer = Localizer::Create(model_, scan_->camera, options);
  ASSERT_TRUE(localizer.ok());
  ASSERT_EQ((*localizer)->Localize(*here_image, 1'000'000'000)->status, FrameStatus::kRelocalized);
  EXPECT_EQ((*localizer)->Localize(*far_image, 1'100'000'000)->status, FrameStatus::kLost);
  EXPECT_EQ((*localizer)->Localize(*far_image, 4'000'000'000)->status, FrameStatus::kRelocalized);
}

TEST_F(LocalizerTest, BadInputIsRefusedByName) {
  ASSERT_NE(model_, nullptr);
  absl::StatusOr<std::unique_ptr<Localizer>> localizer = Localizer::Create(model_, scan_->camera, {});
  ASSERT_TRUE(localizer.ok());
  features::GrayImage small{10, 10, std::vector<uint8_t>(100, 0)};
  absl::StatusOr<FrameLocalization> wrong_size = (*localizer)->Localize(small, 1);
  EXPECT_EQ(wrong_size.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(wrong_size.status().message()), ::testing::HasSubstr("10x10"));

  slam::Model no_index;
  no_index.keyframes = model_->keyframes;
  no_index.landmarks = model_->landmarks;
  absl::StatusOr<std::unique_ptr<Localizer>> refused = Localizer::Create(&no_index, scan_->camera, {});
  EXPECT_THAT(std::string(refused.status().message()), ::testing::HasSubstr("retrieval index"));
}

// Horizontal motion blur over `length_px` pixels (a head turning sideways during exposure).
features::GrayImage MotionBlurred(const features::GrayImage& image, int length_px) {
  features::GrayImage out = image;
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      int sum = 0, count = 0;
      for (int dx = -length_px / 2; dx <= length_px / 2; ++dx) {
        sum += image.pixels[static_cast<size_t>(y) * image.width + std::clamp(x + dx, 0, image.width - 1)];
        ++count;
      }
      out.pixels[static_cast<size_t>(y) * image.width + x] = static_cast<uint8_t>(sum / count);
    }
  }
  return out;
}

// Two frames with nothing to see, then frames whose motion blur fades (the end of a fast
// head turn). Going forwards nothing is known after the blank frames, and a full search
// finds no reliable SIFT matches in the smeared frames until they are sharp enough; flow
// from a neighbouring frame, blurred alike, still follows them, so from the frame the search
// finds the backward fill tracks back into the blurred ones. Each filled frame must lie
// where the builder put it.
TEST_F(LocalizerTest, BackwardFillRecoversTheFramesBeforeTheSearchFoundThePlace) {
  ASSERT_NE(model_, nullptr);
  std::map<int64_t, Rigid3d> built;
  for (const TimedPose& pose : model_->trajectory) built[pose.timestamp_ns] = pose.world_from_camera;
  const auto run = [&](bool fill_backwards) {
    SequenceLocalizerOptions options;
    options.fill_backwards = fill_backwards;
    absl::StatusOr<std::unique_ptr<SequenceLocalizer>> localizer = SequenceLocalizer::Create(model_, scan_->camera, options);
    EXPECT_TRUE(localizer.ok()) << localizer.status();
    for (int i = 30; i < 60; ++i) {
      const RgbdFrame& frame = scan_->frames[i];
      absl::StatusOr<features::GrayImage> image = features::ReadGrayImage(scan_->root / frame.rgb_path);
      EXPECT_TRUE(image.ok()) << image.status();
      // Frames 40-41 blank, 42-47 smeared from 16 px down to 6 px.
      features::GrayImage shown = *image;
      if (i == 40 || i == 41) std::fill(shown.pixels.begin(), shown.pixels.end(), 128);
      if (i >= 42 && i < 48) shown = MotionBlurred(*image, 16 - 2 * (i - 42));
      EXPECT_TRUE((*localizer)->Add(shown, frame.timestamp_ns).ok());
    }
    return *std::move(localizer);
  };
  const std::unique_ptr<SequenceLocalizer> forward_only = run(false);
  const std::unique_ptr<SequenceLocalizer> filled = run(true);
  int lost_forward = 0, lost_filled = 0;
  for (size_t k = 0; k < filled->results().size(); ++k) {
    lost_forward += forward_only->results()[k].status == FrameStatus::kLost;
    const FrameLocalization& result = filled->results()[k];
    lost_filled += result.status == FrameStatus::kLost;
    if (result.status == FrameStatus::kLost) continue;
    ASSERT_TRUE(built.count(result.timestamp_ns));
    EXPECT_LT((built[result.timestamp_ns].translation - result.world_from_camera.translation).norm(), 0.02)
        << "frame " << 30 + k << " " << FrameStatusName(result.status) << " inliers " << result.inliers << " of " << result.matches;
  }
  std::cout << "lost " << lost_forward << " frames going forwards only, " << lost_filled << " with the backward fill ("
            << filled->backward_filled() << " filled)\n";
  EXPECT_GE(lost_forward, 2) << "the blurred stretch should defeat the forward pass";
  EXPECT_EQ(filled->backward_filled(), lost_forward - lost_filled);
  EXPECT_GE(filled->backward_filled(), 2);
}

}  // namespace
}  // namespace a3d::localization

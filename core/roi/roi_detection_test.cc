#include "core/roi/roi_detection.h"

#include <algorithm>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#define A3D_TEST_CONCAT_INNER(a, b) a##b
#define A3D_TEST_CONCAT(a, b) A3D_TEST_CONCAT_INNER(a, b)
#define ASSERT_OK_AND_ASSIGN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                              \
  ASSERT_TRUE(tmp.ok()) << tmp.status();          \
  lhs = *std::move(tmp)
#define ASSERT_OK_AND_ASSIGN(lhs, expr) ASSERT_OK_AND_ASSIGN_IMPL(A3D_TEST_CONCAT(status_or_, __LINE__), lhs, expr)

namespace a3d::roi {
namespace {

// A package-front-like picture: coloured shapes and text on a light ground, seeded.
cv::Mat MakeReference(uint64_t seed, int width = 320, int height = 240) {
  cv::RNG rng(seed);
  cv::Mat image(height, width, CV_8UC3, cv::Scalar(230, 225, 210));
  for (int i = 0; i < 40; ++i) {
    const cv::Scalar colour(rng.uniform(0, 255), rng.uniform(0, 255), rng.uniform(0, 255));
    const cv::Point a(rng.uniform(0, width), rng.uniform(0, height));
    if (i % 3 == 0) {
      cv::circle(image, a, rng.uniform(4, 30), colour, cv::FILLED);
    } else if (i % 3 == 1) {
      cv::rectangle(image, a, a + cv::Point(rng.uniform(5, 60), rng.uniform(5, 40)), colour, cv::FILLED);
    } else {
      cv::putText(image, "A3D" + std::to_string(i), a, cv::FONT_HERSHEY_SIMPLEX, rng.uniform(0.4, 1.2), colour, 2);
    }
  }
  return image;
}

// A look-alike harder than the simulator's (hue shifted, plus a corner badge): the same
// design with its colours changed but the brightness of every pixel kept (the chroma planes
// of YCrCb swapped), so grey-level SIFT matches both the same and only colour tells them apart.
cv::Mat MakeLookalike(const cv::Mat& image) {
  cv::Mat ycrcb;
  cv::cvtColor(image, ycrcb, cv::COLOR_RGB2YCrCb);
  std::vector<cv::Mat> channels;
  cv::split(ycrcb, channels);
  std::swap(channels[1], channels[2]);
  cv::merge(channels, ycrcb);
  cv::Mat out;
  cv::cvtColor(ycrcb, out, cv::COLOR_YCrCb2RGB);
  return out;
}

features::RgbImage ToRgbImage(const cv::Mat& m) {
  features::RgbImage out;
  out.width = m.cols;
  out.height = m.rows;
  out.rgb.assign(m.data, m.data + m.total() * 3);
  return out;
}

RoiReference Reference(int roi_id, const cv::Mat& image, const std::string& name) {
  return RoiReference{roi_id, 0, name, ToRgbImage(image)};
}

// A textured background (grey speckle, seeded) the size of an HD frame, scaled down.
cv::Mat MakeBackground(uint64_t seed, int width = 960, int height = 540) {
  cv::Mat noise(height / 8, width / 8, CV_8UC3);
  cv::RNG(seed).fill(noise, cv::RNG::UNIFORM, 60, 140);
  cv::Mat background;
  cv::resize(noise, background, cv::Size(width, height), 0, 0, cv::INTER_LINEAR);
  return background;
}

// Pastes `image` into `frame` through frame_from_reference (pixel centres).
void Paste(const cv::Mat& image, const cv::Matx33d& frame_from_reference, cv::Mat* frame) {
  cv::Mat warped, mask;
  cv::warpPerspective(image, warped, frame_from_reference, frame->size(), cv::INTER_LINEAR);
  cv::warpPerspective(cv::Mat(image.size(), CV_8U, cv::Scalar(255)), mask, frame_from_reference, frame->size(),
                      cv::INTER_NEAREST);
  warped.copyTo(*frame, mask);
}

cv::Matx33d Placement(double x, double y, double scale, double keystone = 0) {
  // Scale, translate, and a mild perspective (a package seen a little from the side).
  return cv::Matx33d(scale, 0, x, keystone * 0.2, scale, y, keystone * 1e-4, 0, 1);
}

std::vector<Eigen::Vector2d> TrueOutline(const cv::Matx33d& h, int width, int height) {
  std::vector<Eigen::Vector2d> out;
  for (const cv::Point2d c : {cv::Point2d(-0.5, -0.5), cv::Point2d(width - 0.5, -0.5),
                              cv::Point2d(width - 0.5, height - 0.5), cv::Point2d(-0.5, height - 0.5)}) {
    const cv::Vec3d q = h * cv::Vec3d(c.x, c.y, 1);
    out.emplace_back(q[0] / q[2], q[1] / q[2]);
  }
  return out;
}

double Iou(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b) {
  std::vector<cv::Point2f> ca, cb, inter;
  for (const auto& p : a) ca.emplace_back(p.x(), p.y());
  for (const auto& p : b) cb.emplace_back(p.x(), p.y());
  const double i = cv::intersectConvexConvex(ca, cb, inter, true);
  return i / (cv::contourArea(ca) + cv::contourArea(cb) - i);
}

std::vector<RoiDetection> Kept(const FrameDetections& frame) {
  std::vector<RoiDetection> out;
  for (const RoiDetection& d : frame.detections)
    if (d.rejection == RejectionReason::kNone) out.push_back(d);
  return out;
}

TEST(RoiDetectorTest, FindsAReferenceThroughItsHomography) {
  const cv::Mat reference = MakeReference(1);
  ASSERT_OK_AND_ASSIGN(auto detector, RoiDetector::Create({Reference(7, reference, "cereal"),
                                                           Reference(8, MakeReference(2), "soap")}, {}));
  cv::Mat frame = MakeBackground(3);
  const cv::Matx33d truth = Placement(300, 150, 0.9, 0.5);
  Paste(reference, truth, &frame);
  ASSERT_OK_AND_ASSIGN(const FrameDetections result, detector->Detect(ToRgbImage(frame), 4, 1000));
  const std::vector<RoiDetection> kept = Kept(result);
  ASSERT_EQ(kept.size(), 1u);
  EXPECT_EQ(kept[0].roi_id, 7);
  EXPECT_EQ(result.frame_index, 4);
  EXPECT_GT(Iou(kept[0].polygon_px, TrueOutline(truth, reference.cols, reference.rows)), 0.97);
  EXPECT_GT(kept[0].score, 0.9);
  EXPECT_GE(kept[0].inliers, 30);
}

TEST(RoiDetectorTest, ALookalikeGoesToTheReferenceWhoseColoursExplainIt) {
  const cv::Mat base = MakeReference(11);
  const cv::Mat variant = MakeLookalike(base);
  ASSERT_OK_AND_ASSIGN(auto detector,
                       RoiDetector::Create({Reference(1, base, "base"), Reference(2, variant, "variant")}, {}));
  for (int shown : {1, 2}) {
    cv::Mat frame = MakeBackground(12);
    const cv::Matx33d truth = Placement(250, 120, 1.0, 0.3);
    Paste(shown == 1 ? base : variant, truth, &frame);
    ASSERT_OK_AND_ASSIGN(const FrameDetections result, detector->Detect(ToRgbImage(frame), 0, 0));
    const std::vector<RoiDetection> kept = Kept(result);
    ASSERT_EQ(kept.size(), 1u) << "showing ROI " << shown;
    EXPECT_EQ(kept[0].roi_id, shown);
    EXPECT_GT(Iou(kept[0].polygon_px, TrueOutline(truth, base.cols, base.rows)), 0.95);
    // The other reference matched the same place in grey and lost the contest.
    const int losers = std::count_if(result.detections.begin(), result.detections.end(), [&](const RoiDetection& d) {
      return d.roi_id != shown && d.rejection == RejectionReason::kLookalike;
    });
    EXPECT_GE(losers, 1) << "showing ROI " << shown;
  }
}

TEST(RoiDetectorTest, FindsTwoPlacementsOfOneProduct) {
  const cv::Mat reference = MakeReference(21, 240, 180);
  ASSERT_OK_AND_ASSIGN(auto detector, RoiDetector::Create({Reference(3, reference, "tea")}, {}));
  cv::Mat frame = MakeBackground(22);
  const cv::Matx33d left = Placement(100, 150, 1.0), right = Placement(520, 200, 1.1);
  Paste(reference, left, &frame);
  Paste(reference, right, &frame);
  ASSERT_OK_AND_ASSIGN(const FrameDetections result, detector->Detect(ToRgbImage(frame), 0, 0));
  std::vector<RoiDetection> kept = Kept(result);
  ASSERT_EQ(kept.size(), 2u);
  std::sort(kept.begin(), kept.end(),
            [](const RoiDetection& a, const RoiDetection& b) { return a.polygon_px[0].x() < b.polygon_px[0].x(); });
  EXPECT_GT(Iou(kept[0].polygon_px, TrueOutline(left, reference.cols, reference.rows)), 0.95);
  EXPECT_GT(Iou(kept[1].polygon_px, TrueOutline(right, reference.cols, reference.rows)), 0.95);
}

TEST(RoiDetectorTest, PolygonSanityRejectsImplausibleHomographies) {
  const RoiDetectorOptions options;
  auto check = [&](const Eigen::Matrix3d& h) { return CheckPolygon(h, 320, 240, 1280, 720, options); };
  Eigen::Matrix3d plausible;
  plausible << 0.8, 0.05, 300, 0.1, 0.8, 200, 1e-4, 0, 1;
  EXPECT_EQ(check(plausible), RejectionReason::kNone);
  Eigen::Matrix3d tiny = Eigen::Matrix3d::Identity() * 0.05;
  tiny(2, 2) = 1;
  EXPECT_EQ(check(tiny), RejectionReason::kPolygon);  // 16 x 12 px
  Eigen::Matrix3d mirrored;  // folds the reference over itself along a diagonal: a bow tie
  mirrored << 1, 0, 100, 0, 1, 100, 0.004, 0.004, 1;
  EXPECT_EQ(check(mirrored), RejectionReason::kPolygon);
  Eigen::Matrix3d squashed;  // 20 times wider than high against the reference's 4:3
  squashed << 2.0, 0, 100, 0, 0.1, 300, 0, 0, 1;
  EXPECT_EQ(check(squashed), RejectionReason::kPolygon);
  Eigen::Matrix3d sheared;  // 20 degree corners
  sheared << 1, 2.7, 100, 0, 1, 100, 0, 0, 1;
  EXPECT_EQ(check(sheared), RejectionReason::kPolygon);
  Eigen::Matrix3d covering = Eigen::Matrix3d::Identity() * 4.5;  // the whole frame and more
  covering(2, 2) = 1;
  EXPECT_EQ(check(covering), RejectionReason::kPolygon);
}

// Frames of a package sliding across the view (the scanner walking past), detected.
std::vector<FrameDetections> SlidingSequence(const RoiDetector& detector, const cv::Mat& reference, int frames,
                                             int64_t period_ns) {
  std::vector<FrameDetections> out;
  const cv::Mat background = MakeBackground(31, 1200, 540);
  for (int i = 0; i < frames; ++i) {
    // The camera pans: background and package move together by 40 px a frame.
    cv::Mat frame = background(cv::Rect(40 * i, 0, 960 - 0, 540)).clone();
    Paste(reference, Placement(400 - 40 * i, 150, 0.9, 0.2), &frame);
    auto result = detector.Detect(ToRgbImage(frame), i, i * period_ns);
    EXPECT_TRUE(result.ok()) << result.status();
    out.push_back(*std::move(result));
  }
  return out;
}

TEST(RoiTemporalFilterTest, DropsADetectionTheNeighbouringFramesContradict) {
  const cv::Mat reference = MakeReference(41);
  ASSERT_OK_AND_ASSIGN(auto detector, RoiDetector::Create({Reference(5, reference, "milk")}, {}));
  std::vector<FrameDetections> frames = SlidingSequence(*detector, reference, 5, 200'000'000);
  for (const FrameDetections& f : frames) ASSERT_EQ(Kept(f).size(), 1u) << "frame " << f.frame_index;
  // Frame 2's homography is corrupted: the outline lands 25 % of its size to the right and
  // sheared, as a RANSAC fit on a wrong consensus would.
  RoiDetection& bad = frames[2].detections[0];
  Eigen::Matrix3d corruption;
  corruption << 1, 0.3, 70, 0, 1, 0, 0, 0, 1;
  bad.frame_from_reference = corruption * bad.frame_from_reference;
  FilterTemporally(detector->options(), &frames);
  for (const FrameDetections& f : frames) {
    EXPECT_EQ(f.detections[0].rejection, f.frame_index == 2 ? RejectionReason::kTemporal : RejectionReason::kNone)
        << "frame " << f.frame_index;
  }
}

TEST(RoiTemporalFilterTest, AnUnconfirmedDetectionStaysOnlyWithoutNeighbourFrames) {
  const cv::Mat reference = MakeReference(51);
  ASSERT_OK_AND_ASSIGN(auto detector, RoiDetector::Create({Reference(6, reference, "rice")}, {}));
  std::vector<FrameDetections> frames = SlidingSequence(*detector, reference, 3, 200'000'000);
  // Frames 0 and 2 lose their detection (the package was not found there): frame 1's is then
  // confirmed by nobody while neighbour frames exist.
  frames[0].detections.clear();
  frames[2].detections.clear();
  std::vector<FrameDetections> strict = frames;
  FilterTemporally(detector->options(), &strict);
  EXPECT_EQ(strict[1].detections[0].rejection, RejectionReason::kTemporal);
  RoiDetectorOptions lenient = detector->options();
  lenient.require_temporal_support = false;
  std::vector<FrameDetections> relaxed = frames;
  FilterTemporally(lenient, &relaxed);
  EXPECT_EQ(relaxed[1].detections[0].rejection, RejectionReason::kNone);
  // With the other frames 1 s away (inside the 1.5 s window, outside the 0.5 s support
  // window), no confirmation is expected: kept.
  std::vector<FrameDetections> sparse = frames;
  sparse[0].timestamp_ns = -1'000'000'000;
  sparse[1].timestamp_ns = 0;
  sparse[2].timestamp_ns = 1'000'000'000;
  FilterTemporally(detector->options(), &sparse);
  EXPECT_EQ(sparse[1].detections[0].rejection, RejectionReason::kNone);
  // Alone in its window (the other frames are 5 s away), it is kept even when strict.
  frames[0].timestamp_ns = -5'000'000'000;
  frames[2].timestamp_ns = 5'000'000'000;
  FilterTemporally(detector->options(), &frames);
  EXPECT_EQ(frames[1].detections[0].rejection, RejectionReason::kNone);
}

TEST(RoiDetectorTest, BadReferencesAreRefusedByName) {
  const cv::Mat flat(240, 320, CV_8UC3, cv::Scalar(128, 128, 128));
  RoiDetectorOptions strict;
  strict.skip_featureless_references = false;
  auto featureless = RoiDetector::Create({Reference(1, flat, "blank label"), Reference(2, MakeReference(1), "a")}, strict);
  ASSERT_FALSE(featureless.ok());
  EXPECT_EQ(featureless.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(featureless.status().message(), ::testing::HasSubstr("blank label"));
  // By default it is left out and named, and the others are searched for.
  auto lenient = RoiDetector::Create({Reference(1, flat, "blank label"), Reference(2, MakeReference(1), "a")}, {});
  ASSERT_TRUE(lenient.ok()) << lenient.status();
  ASSERT_EQ((*lenient)->skipped_references().size(), 1u);
  EXPECT_THAT((*lenient)->skipped_references()[0], ::testing::HasSubstr("blank label"));
  EXPECT_FALSE(RoiDetector::Create({Reference(1, flat, "blank label")}, {}).ok());
  auto twice = RoiDetector::Create({Reference(1, MakeReference(1), "a"), Reference(1, MakeReference(2), "b")}, {});
  ASSERT_FALSE(twice.ok());
  EXPECT_THAT(twice.status().message(), ::testing::HasSubstr("ROI 1, part 0"));
  EXPECT_FALSE(RoiDetector::Create({}, {}).ok());
  RoiDetectorOptions bad;
  bad.ratio = 1.5;
  auto status = RoiDetector::Create({Reference(1, MakeReference(1), "a")}, bad).status();
  EXPECT_THAT(status.message(), ::testing::HasSubstr("ratio"));
}

}  // namespace
}  // namespace a3d::roi

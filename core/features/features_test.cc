#include "core/features/features.h"

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d::features {
namespace {

using ::testing::HasSubstr;

// Random filled circles and rectangles of random grey levels, lightly blurred: corners and
// blobs at many scales, like a cluttered shelf.
cv::Mat TexturedImage(int width, int height, uint32_t seed) {
  std::mt19937 rng(seed);
  auto uniform = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
  cv::Mat image(height, width, CV_8UC1, cv::Scalar(128));
  for (int i = 0; i < 150; ++i) {
    const cv::Scalar grey(uniform(0, 255));
    const cv::Point centre(uniform(0, width - 1), uniform(0, height - 1));
    if (i % 2 == 0) {
      cv::circle(image, centre, uniform(3, 25), grey, cv::FILLED, cv::LINE_AA);
    } else {
      cv::rectangle(image, centre, centre + cv::Point(uniform(4, 40), uniform(4, 40)), grey,
                    cv::FILLED);
    }
  }
  cv::GaussianBlur(image, image, cv::Size(0, 0), 1.0);
  return image;
}

GrayImage ToGray(const cv::Mat& mat) {
  GrayImage image;
  image.width = mat.cols;
  image.height = mat.rows;
  image.pixels.assign(mat.datastart, mat.dataend);
  return image;
}

DepthImage ConstantDepth(int width, int height, float depth_m) {
  return DepthImage{width, height,
                    std::vector<float>(static_cast<size_t>(width) * height, depth_m)};
}

class SiftTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    mat_ = new cv::Mat(TexturedImage(320, 240, 7));
    image_ = new GrayImage(ToGray(*mat_));
  }
  static void TearDownTestSuite() {
    delete image_;
    delete mat_;
  }
  static cv::Mat* mat_;
  static GrayImage* image_;
};
cv::Mat* SiftTest::mat_ = nullptr;
GrayImage* SiftTest::image_ = nullptr;

TEST_F(SiftTest, FindsKeypointsOnTextureStrongestFirst) {
  SiftOptions options;
  options.max_features = 0;  // no limit
  auto features = ExtractSift(*image_, nullptr, options);
  ASSERT_TRUE(features.ok()) << features.status();
  ASSERT_GT(features->keypoints.size(), 200u);
  EXPECT_EQ(features->descriptors.rows(), static_cast<Eigen::Index>(features->keypoints.size()));
  for (size_t i = 0; i < features->keypoints.size(); ++i) {
    const Keypoint& k = features->keypoints[i];
    EXPECT_GE(k.pixel.x(), 0);
    EXPECT_LT(k.pixel.x(), image_->width);
    EXPECT_GE(k.pixel.y(), 0);
    EXPECT_LT(k.pixel.y(), image_->height);
    EXPECT_GT(k.size, 0);
    // OpenCV up-samples first, so octaves start at -1; 320x240 has at most ~7 octaves.
    EXPECT_GE(k.octave, -1);
    EXPECT_LE(k.octave, 7);
    EXPECT_EQ(k.depth_m, 0);
    if (i > 0) {
      EXPECT_GE(features->keypoints[i - 1].response, k.response);
    }
  }
  // Up-sampled octave -1 (small blobs) and coarser ones both occur: the packed octave byte
  // was decoded as signed.
  const auto [lowest, highest] =
      std::minmax_element(features->keypoints.begin(), features->keypoints.end(),
                          [](const Keypoint& a, const Keypoint& b) { return a.octave < b.octave; });
  EXPECT_EQ(lowest->octave, -1);
  EXPECT_GE(highest->octave, 1);
  // 8-bit descriptors of SIFT's normalised (norm 512, clipped at 0.2) histograms.
  const double norm = features->descriptors.row(0).cast<double>().norm();
  EXPECT_GT(norm, 400);
  EXPECT_LT(norm, 530);
}

TEST_F(SiftTest, MaxFeaturesKeepsTheStrongest) {
  SiftOptions options;
  options.max_features = 0;
  auto all = ExtractSift(*image_, nullptr, options);
  options.max_features = 50;
  auto limited = ExtractSift(*image_, nullptr, options);
  ASSERT_TRUE(all.ok() && limited.ok());
  ASSERT_GT(all->keypoints.size(), 100u);
  ASSERT_EQ(limited->keypoints.size(), 50u);
  EXPECT_EQ(limited->descriptors.rows(), 50);
  // The 50 kept are the 50 strongest of the unlimited run (same detector, same image).
  EXPECT_GE(limited->keypoints.back().response, all->keypoints[49].response - 1e-7f);
  EXPECT_FLOAT_EQ(limited->keypoints.front().response, all->keypoints.front().response);
}

TEST_F(SiftTest, RejectsBadSizes) {
  const SiftOptions options;
  EXPECT_EQ(ExtractSift(GrayImage{}, nullptr, options).status().code(),
            absl::StatusCode::kInvalidArgument);
  GrayImage short_buffer = *image_;
  short_buffer.pixels.pop_back();
  EXPECT_EQ(ExtractSift(short_buffer, nullptr, options).status().code(),
            absl::StatusCode::kInvalidArgument);
  const DepthImage wrong_size = ConstantDepth(image_->width - 1, image_->height, 1.0f);
  const auto status = ExtractSift(*image_, &wrong_size, options).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(status.message()), HasSubstr("depth image is 319x240"));
}

TEST_F(SiftTest, DepthComesFromTheDepthImageAndIsZeroOnTheStepEdge) {
  SiftOptions options;
  options.max_features = 0;
  auto no_depth = ExtractSift(*image_, nullptr, options);
  ASSERT_TRUE(no_depth.ok()) << no_depth.status();
  // The scene is at 2 m left of column `edge` (that of the strongest keypoint), 3 m from it on.
  const long edge = std::lround(no_depth->keypoints[0].pixel.x());
  DepthImage depth = ConstantDepth(image_->width, image_->height, 2.0f);
  for (int y = 0; y < depth.height; ++y) {
    for (int x = edge; x < depth.width; ++x) depth.depth_m[y * depth.width + x] = 3.0f;
  }
  auto features = ExtractSift(*image_, &depth, options);
  ASSERT_TRUE(features.ok()) << features.status();
  int on_edge = 0;
  for (const Keypoint& k : features->keypoints) {
    const long x = std::lround(k.pixel.x());
    if (x == edge - 1 || x == edge) {
      EXPECT_EQ(k.depth_m, 0) << k.pixel.transpose();
      ++on_edge;
    } else {
      EXPECT_EQ(k.depth_m, x < edge ? 2.0f : 3.0f) << k.pixel.transpose();
    }
  }
  EXPECT_GE(on_edge, 1);
  EXPECT_EQ(features->keypoints.size(), no_depth->keypoints.size());
}

TEST(SampleDepth, FlatStepHoleRangeAndBorders) {
  const SiftOptions options;  // 3 % edge ratio, [0.2, 8] m
  DepthImage depth = ConstantDepth(20, 10, 2.0f);
  auto set = [&](int x, int y, float value) { depth.depth_m[y * depth.width + x] = value; };
  EXPECT_FLOAT_EQ(SampleDepth(depth, {5.0f, 5.0f}, options), 2.0f);

  set(11, 5, 2.05f);  // 2.5 % away: a slanted surface, kept
  EXPECT_FLOAT_EQ(SampleDepth(depth, {10.2f, 5.3f}, options), 2.0f);
  set(11, 5, 2.07f);  // 3.5 % away: a depth edge next to (10, 5)
  EXPECT_EQ(SampleDepth(depth, {10.2f, 5.3f}, options), 0);
  EXPECT_FLOAT_EQ(SampleDepth(depth, {11.0f, 5.0f}, options), 0);  // its own 3x3 has 2.0 (3.4 %)

  set(3, 2, 0.0f);  // a hole next to (4, 3) is ignored; at the pixel itself it is invalid
  EXPECT_FLOAT_EQ(SampleDepth(depth, {4.0f, 3.0f}, options), 2.0f);
  EXPECT_EQ(SampleDepth(depth, {2.6f, 1.6f}, options), 0);  // rounds to (3, 2)
  set(7, 7, std::nanf(""));
  EXPECT_EQ(SampleDepth(depth, {7.0f, 7.0f}, options), 0);

  // Rounded pixel: (-0.4, 9.4) is pixel (0, 9), a corner with a 2x2 neighbourhood.
  EXPECT_FLOAT_EQ(SampleDepth(depth, {-0.4f, 9.4f}, options), 2.0f);
  EXPECT_EQ(SampleDepth(depth, {-0.6f, 5.0f}, options), 0);
  EXPECT_EQ(SampleDepth(depth, {5.0f, 9.6f}, options), 0);
  EXPECT_EQ(SampleDepth(depth, {19.6f, 5.0f}, options), 0);

  const DepthImage too_near = ConstantDepth(5, 5, 0.1f);
  const DepthImage too_far = ConstantDepth(5, 5, 9.0f);
  EXPECT_EQ(SampleDepth(too_near, {2.0f, 2.0f}, options), 0);
  EXPECT_EQ(SampleDepth(too_far, {2.0f, 2.0f}, options), 0);
}

TEST(DescriptorDistance, MatchesReference) {
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> byte(0, 255);
  std::vector<uint8_t> a(128), b(128);
  for (int trial = 0; trial < 100; ++trial) {
    int64_t expected = 0;
    for (int i = 0; i < 128; ++i) {
      a[i] = static_cast<uint8_t>(byte(rng));
      b[i] = static_cast<uint8_t>(byte(rng));
      expected += (a[i] - b[i]) * (a[i] - b[i]);
    }
    EXPECT_EQ(DescriptorDistanceSquared(a.data(), b.data()), expected);
  }
  std::fill(a.begin(), a.end(), 0);
  std::fill(b.begin(), b.end(), 255);
  EXPECT_EQ(DescriptorDistanceSquared(a.data(), b.data()), 128 * 255 * 255);
  EXPECT_EQ(DescriptorDistanceSquared(b.data(), a.data()), 128 * 255 * 255);
  EXPECT_EQ(DescriptorDistanceSquared(a.data(), a.data()), 0);
}

Descriptors Rows(std::initializer_list<std::pair<int, int>> first_two_bytes) {
  Descriptors d = Descriptors::Zero(static_cast<Eigen::Index>(first_two_bytes.size()), 128);
  int r = 0;
  for (const auto& [b0, b1] : first_two_bytes) {
    d(r, 0) = static_cast<uint8_t>(b0);
    d(r, 1) = static_cast<uint8_t>(b1);
    ++r;
  }
  return d;
}

TEST(MatchDescriptors, RatioTestCrossCheckAndEmptyInputs) {
  const Descriptors query = Rows({{100, 100}, {0, 0}});
  // Query 0: nearest at 10, second at 100 (distinct). Query 1: 50 vs 52 (ambiguous).
  const Descriptors train = Rows({{110, 100}, {100, 200}, {50, 0}, {0, 52}});
  const auto matches = MatchDescriptors(query, train, 0.8);
  ASSERT_EQ(matches.size(), 1u);
  EXPECT_EQ(matches[0].query, 0);
  EXPECT_EQ(matches[0].train, 0);
  EXPECT_NEAR(matches[0].distance, 10.0f, 1e-4);
  EXPECT_EQ(MatchDescriptors(query, train, 0.99).size(), 2u);

  // Cross check: train row 0's nearest query is query 0, but with query {108,100} added
  // it is that one, so query 0's match fails the check.
  const Descriptors query2 = Rows({{100, 100}, {108, 100}});
  EXPECT_EQ(MatchDescriptors(query2, train, 0.8, false).size(), 2u);
  const auto checked = MatchDescriptors(query2, train, 0.8, true);
  ASSERT_EQ(checked.size(), 1u);
  EXPECT_EQ(checked[0].query, 1);

  EXPECT_TRUE(MatchDescriptors(Descriptors(0, 128), train).empty());
  EXPECT_TRUE(MatchDescriptors(query, Descriptors(0, 128)).empty());
  // One train row: no second neighbour, the nearest is kept for every query.
  EXPECT_EQ(MatchDescriptors(query, Rows({{90, 90}})).size(), 2u);
}

TEST_F(SiftTest, ShiftedImageMatchesAtTheShift) {
  const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, 7, 0, 1, 3);
  cv::Mat shifted;
  cv::warpAffine(*mat_, shifted, shift, mat_->size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  SiftOptions options;
  options.max_features = 500;
  auto a = ExtractSift(*image_, nullptr, options);
  auto b = ExtractSift(ToGray(shifted), nullptr, options);
  ASSERT_TRUE(a.ok() && b.ok());
  for (bool cross_check : {false, true}) {
    const auto matches = MatchDescriptors(a->descriptors, b->descriptors, 0.8, cross_check);
    ASSERT_GT(matches.size(), 150u) << "cross_check " << cross_check;
    int at_shift = 0;
    for (const DescriptorMatch& m : matches) {
      const Eigen::Vector2f offset = b->keypoints[m.train].pixel - a->keypoints[m.query].pixel;
      if ((offset - Eigen::Vector2f(7, 3)).norm() <= 1.0f) ++at_shift;
      EXPECT_NEAR(m.distance,
                  std::sqrt(static_cast<float>(DescriptorDistanceSquared(
                      a->descriptors.row(m.query).data(), b->descriptors.row(m.train).data()))),
                  1e-2);
    }
    EXPECT_GT(at_shift, 0.9 * matches.size()) << at_shift << " of " << matches.size();
  }
}

TEST(ReadImages, GreyAndDepthRoundTripAndErrorsNameThePath) {
  testing::TempDir dir;
  const cv::Mat grey = TexturedImage(40, 30, 1);
  ASSERT_TRUE(cv::imwrite((dir / "grey.png").string(), grey));
  auto read = ReadGrayImage(dir / "grey.png");
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->width, 40);
  EXPECT_EQ(read->height, 30);
  EXPECT_EQ(read->at(13, 17), grey.at<uint8_t>(17, 13));
  EXPECT_EQ(read->pixels, ToGray(grey).pixels);

  cv::Mat depth16(4, 5, CV_16UC1, cv::Scalar(0));
  depth16.at<uint16_t>(1, 2) = 5000;
  depth16.at<uint16_t>(3, 4) = 65535;
  ASSERT_TRUE(cv::imwrite((dir / "depth.png").string(), depth16));
  auto depth = ReadDepthImage(dir / "depth.png", 5000.0);
  ASSERT_TRUE(depth.ok()) << depth.status();
  EXPECT_EQ(depth->width, 5);
  EXPECT_EQ(depth->height, 4);
  EXPECT_FLOAT_EQ(depth->at(2, 1), 1.0f);
  EXPECT_FLOAT_EQ(depth->at(4, 3), 13.107f);
  EXPECT_EQ(depth->at(0, 0), 0.0f);

  const auto missing = ReadGrayImage(dir / "missing.png").status();
  EXPECT_EQ(missing.code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(missing.message()), HasSubstr("missing.png"));
  EXPECT_EQ(ReadDepthImage(dir / "missing.png", 1000).status().code(), absl::StatusCode::kNotFound);

  testing::WriteTextFile(dir / "garbage.png", "not a png at all");
  const auto garbage = ReadGrayImage(dir / "garbage.png").status();
  EXPECT_EQ(garbage.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(garbage.message()), HasSubstr("garbage.png"));

  const auto eight_bit = ReadDepthImage(dir / "grey.png", 1000).status();
  EXPECT_EQ(eight_bit.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(eight_bit.message()), HasSubstr("grey.png"));
  EXPECT_THAT(std::string(eight_bit.message()), HasSubstr("CV_8UC1"));
  cv::Mat colour16(4, 5, CV_16UC3, cv::Scalar(1, 2, 3));
  ASSERT_TRUE(cv::imwrite((dir / "colour16.png").string(), colour16));
  EXPECT_THAT(std::string(ReadDepthImage(dir / "colour16.png", 1000).status().message()),
              HasSubstr("CV_16UC3"));
  EXPECT_EQ(ReadDepthImage(dir / "depth.png", 0).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace a3d::features

#include "core/scan/scan_testing.h"

#include <random>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"

namespace a3d::testing {
namespace fs = std::filesystem;
namespace {

constexpr int64_t kStartNs = 1'305'031'102'175'304'123;  // ns digits on purpose

Rigid3d RandomPose(std::mt19937& rng) {
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  const Eigen::Quaterniond rotation(unit(rng), unit(rng), unit(rng), unit(rng));
  return Rigid3d(rotation.normalized(), Eigen::Vector3d(unit(rng), unit(rng), unit(rng)) * 3.0);
}

void WritePng(const fs::path& path, const cv::Mat& image) {
  fs::create_directories(path.parent_path());
  ASSERT_TRUE(cv::imwrite(path.string(), image)) << path;
}

}  // namespace

RgbdScan MakeSyntheticScan(int frame_count, bool with_hd) {
  std::mt19937 rng(7);
  RgbdScan scan;
  scan.layout = ScanLayout::kTum;
  scan.camera = Camera::Pinhole(640, 480, 517.3, 516.5, 318.6, 255.3);
  scan.depth_scale = 5000.0;
  for (int k = 0; k < frame_count; ++k) {
    const int64_t t_ns = kStartNs + k * 33'333'337LL;
    scan.rgb.push_back({t_ns, absl::StrCat("rgb/", k, ".png")});
    scan.depth.push_back({t_ns + 3'100'001, absl::StrCat("depth/", k, ".png")});
  }
  for (int k = 0; k < frame_count * 3; ++k) {
    scan.trajectory.push_back({kStartNs + k * 10'000'001LL, RandomPose(rng)});
  }
  if (with_hd) {
    HdColourStream hd;
    hd.camera = Camera::Pinhole(1920, 1080, 1400.5, 1401.25, 960.5, 540.5);
    hd.camera.model = CameraModelType::kOpenCvRadTan;
    hd.camera.distortion = {0.1, -0.05, 0.001, -0.002, 0.01};
    hd.rgb_from_hd = RandomPose(rng);
    for (int k = 0; k < frame_count; ++k) {
      hd.images.push_back({kStartNs + 1'000 + k * 41'666'667LL, absl::StrCat("hd/", k, ".jpg")});
    }
    scan.hd = hd;
  }
  return scan;
}

void WriteDepthPng(const fs::path& path, int width, int height, uint16_t value, int zero_pixels) {
  cv::Mat depth(height, width, CV_16UC1, cv::Scalar(value));
  for (int i = 0; i < zero_pixels; ++i) depth.at<uint16_t>(i / width, i % width) = 0;
  WritePng(path, depth);
}

void WriteGrey8Png(const fs::path& path, int width, int height) {
  WritePng(path, cv::Mat(height, width, CV_8UC1, cv::Scalar(100)));
}

void WriteColourPng(const fs::path& path, int width, int height) {
  WritePng(path, cv::Mat(height, width, CV_8UC3, cv::Scalar(10, 20, 30)));
}

std::string ReplaceLine(std::string text, int line_number, std::string_view replacement) {
  size_t begin = 0;
  for (int i = 1; i < line_number; ++i) begin = text.find('\n', begin) + 1;
  const size_t end = text.find('\n', begin);
  return text.replace(begin, end == std::string::npos ? text.size() - begin : end - begin,
                      replacement);
}

void ExpectErrorAt(const absl::Status& status, absl::StatusCode code, std::string_view file,
                   int line) {
  EXPECT_EQ(status.code(), code) << status;
  const std::string message(status.message());
  EXPECT_NE(message.find(file), std::string::npos)
      << "message does not name " << file << ": " << status;
  if (line > 0) {
    const std::string where = std::string(file) + ":" + std::to_string(line);
    EXPECT_NE(message.find(where), std::string::npos)
        << "message does not name " << where << ": " << status;
  }
}

}  // namespace a3d::testing

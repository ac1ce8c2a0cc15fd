#include "core/scan/camera_json.h"

#include "core/scan/scan_testing.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

using ::a3d::testing::ExpectErrorAt;

constexpr std::string_view kValid = R"({
  "width": 640,
  "height": 480,
  "fx": 517.3,
  "fy": 516.5,
  "cx": 318.6,
  "cy": 255.3,
  "model": "opencv",
  "distortion": [0.2624, -0.9531, -0.0054, 0.0026, 1.1633],
  "depth_scale": 5000,
  "hd_camera": {
    "width": 1920,
    "height": 1080,
    "fx": 1400,
    "fy": 1400,
    "cx": 959.5,
    "cy": 539.5,
    "rgb_from_hd": {
      "quaternion_xyzw": [0, 0, 0, 1],
      "translation_m": [0.052, 0, 0]
    }
  }
}
)";

// kValid with the first occurrence of `from` replaced by `to`.
std::string ValidWith(std::string_view from, std::string_view to) {
  std::string text(kValid);
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return text.replace(at, from.size(), to);
}

TEST(CameraJsonTest, ParsesAllKeys) {
  absl::StatusOr<ScanCameraConfig> config = ParseCameraJson(kValid, "camera.json");
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_EQ(config->camera.width, 640);
  EXPECT_EQ(config->camera.model, CameraModelType::kOpenCvRadTan);
  EXPECT_EQ(config->camera.distortion.size(), 5u);
  EXPECT_DOUBLE_EQ(config->camera.fx, 517.3);
  EXPECT_EQ(config->depth_scale, 5000.0);
  ASSERT_TRUE(config->hd.has_value());
  EXPECT_EQ(config->hd->camera.width, 1920);
  EXPECT_EQ(config->hd->camera.model, CameraModelType::kPinhole);
  EXPECT_EQ(config->hd->image_list, "hd_rgb.txt");
  EXPECT_DOUBLE_EQ(config->hd->rgb_from_hd.translation.x(), 0.052);
}

TEST(CameraJsonTest, OptionalKeysDefault) {
  absl::StatusOr<ScanCameraConfig> config = ParseCameraJson(
      R"({"width": 640, "height": 480, "fx": 525, "fy": 525, "cx": 319.5, "cy": 239.5})",
      "camera.json");
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_EQ(config->camera.model, CameraModelType::kPinhole);
  EXPECT_FALSE(config->depth_scale.has_value());
  EXPECT_FALSE(config->hd.has_value());
}

TEST(CameraJsonTest, FormatRoundTrips) {
  absl::StatusOr<ScanCameraConfig> config = ParseCameraJson(kValid, "camera.json");
  ASSERT_TRUE(config.ok()) << config.status();
  config->hd->rgb_from_hd = Rigid3d(Eigen::Quaterniond(0.9, 0.1, -0.2, 0.3).normalized(),
                                    Eigen::Vector3d(0.05, -0.01, 0.002));
  absl::StatusOr<ScanCameraConfig> again =
      ParseCameraJson(FormatCameraJson(*config), "camera.json");
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->camera.distortion, config->camera.distortion);
  EXPECT_EQ(again->camera.cy, config->camera.cy);
  EXPECT_EQ(again->hd->camera.fx, config->hd->camera.fx);
  EXPECT_LT(RotationDistanceDeg(again->hd->rgb_from_hd, config->hd->rgb_from_hd), 1e-9);
  EXPECT_LT(TranslationDistance(again->hd->rgb_from_hd, config->hd->rgb_from_hd), 1e-12);
}

TEST(CameraJsonTest, MissingKeyIsNamed) {
  const absl::Status status =
      ParseCameraJson(ValidWith("\"fy\": 516.5,", ""), "camera.json").status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "camera.json", 0);
  EXPECT_NE(status.message().find("missing key 'fy'"), std::string_view::npos) << status;
}

TEST(CameraJsonTest, WrongTypeNamesLineAndKey) {
  const absl::Status status =
      ParseCameraJson(ValidWith("\"fx\": 517.3", "\"fx\": \"517.3\""), "camera.json").status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "camera.json", 4);
  EXPECT_NE(status.message().find("'fx': expected a number, found string"), std::string_view::npos)
      << status;
}

TEST(CameraJsonTest, NonIntegerWidthIsRejected) {
  const absl::Status status =
      ParseCameraJson(ValidWith("\"width\": 640", "\"width\": 640.5"), "camera.json").status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "camera.json", 2);
  EXPECT_NE(status.message().find("'width'"), std::string_view::npos) << status;
}

TEST(CameraJsonTest, NestedErrorsNameThePath) {
  const absl::Status status =
      ParseCameraJson(ValidWith("[0, 0, 0, 1]", "[0, 0, 1]"), "camera.json").status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "camera.json", 19);
  EXPECT_NE(status.message().find("'hd_camera.rgb_from_hd.quaternion_xyzw': expected an array "
                                  "of 4 numbers"),
            std::string_view::npos)
      << status;
}

TEST(CameraJsonTest, MissingHdKeyNamesTheHdObject) {
  const absl::Status status =
      ParseCameraJson(ValidWith("\"cx\": 959.5,", ""), "camera.json").status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "camera.json", 11);
  EXPECT_NE(status.message().find("missing key 'cx' in 'hd_camera'"), std::string_view::npos)
      << status;
}

TEST(CameraJsonTest, BadQuaternionNormIsRejected) {
  const absl::Status status =
      ParseCameraJson(ValidWith("[0, 0, 0, 1]", "[0, 0, 0, 2]"), "camera.json").status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "camera.json", 18);
  EXPECT_NE(status.message().find("norm"), std::string_view::npos) << status;
}

TEST(CameraJsonTest, InvalidCameraAndModelAreRejected) {
  EXPECT_EQ(ParseCameraJson(ValidWith("\"opencv\"", "\"kannala\""), "camera.json").status().code(),
            absl::StatusCode::kInvalidArgument);
  const absl::Status status =
      ParseCameraJson(ValidWith("\"opencv\"", "\"pinhole\""), "camera.json").status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("distortion"), std::string_view::npos) << status;
  EXPECT_FALSE(
      ParseCameraJson(ValidWith("\"depth_scale\": 5000", "\"depth_scale\": -1"), "camera.json")
          .ok());
}

TEST(CameraJsonTest, SyntaxErrorNamesLine) {
  const absl::Status status =
      ParseCameraJson(ValidWith("\"height\": 480,", "\"height\": 480,,"), "camera.json").status();
  ExpectErrorAt(status, absl::StatusCode::kInvalidArgument, "camera.json", 3);
  EXPECT_NE(status.message().find("not valid JSON"), std::string_view::npos) << status;
  EXPECT_FALSE(ParseCameraJson("", "camera.json").ok());
  EXPECT_FALSE(ParseCameraJson("[1, 2]", "camera.json").ok());
}

TEST(LoadScanCameraTest, DefaultsWhenAbsentAndFlagsIt) {
  testing::TempDir dir;
  RgbdScan scan;
  ASSERT_TRUE(LoadScanCamera(dir.path(), {KinectDefaultCamera(), 1000.0, "kinect"}, &scan).ok());
  EXPECT_TRUE(scan.intrinsics_defaulted);
  EXPECT_EQ(scan.intrinsics_source, "kinect");
  EXPECT_EQ(scan.camera.fx, 525.0);
  EXPECT_EQ(scan.camera.cy, 239.5);
  EXPECT_EQ(scan.depth_scale, 1000.0);
}

TEST(LoadScanCameraTest, ReadsHdListAndReportsItMissing) {
  testing::TempDir dir;
  testing::WriteTextFile(dir / "camera.json", kValid);
  RgbdScan scan;
  const absl::Status missing =
      LoadScanCamera(dir.path(), {KinectDefaultCamera(), 1000.0, ""}, &scan);
  ExpectErrorAt(missing, absl::StatusCode::kNotFound, "hd_rgb.txt", 0);
  testing::WriteTextFile(dir / "hd_rgb.txt", "# hd\n1.0 hd/1.jpg\n2.0 hd/2.jpg\n");
  ASSERT_TRUE(LoadScanCamera(dir.path(), {KinectDefaultCamera(), 1000.0, ""}, &scan).ok());
  EXPECT_FALSE(scan.intrinsics_defaulted);
  EXPECT_EQ(scan.intrinsics_source, "camera.json");
  EXPECT_EQ(scan.depth_scale, 5000.0);  // from the file, not the default
  ASSERT_TRUE(scan.hd.has_value());
  EXPECT_EQ(scan.hd->images.size(), 2u);
}

}  // namespace
}  // namespace a3d

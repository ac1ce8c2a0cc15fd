#include "core/sim/sim_config.h"

#include <opencv2/imgproc.hpp>

#include "core/sim/depth_model.h"
#include "core/sim/roi_polygons.h"
#include "core/sim/scene_builder.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d::sim {
namespace {

using ::testing::HasSubstr;

TEST(SimConfig, PresetsValidateAndUnknownPresetIsAnError) {
  for (const char* preset : {"small", "paper"}) {
    const auto config = PresetConfig(preset, 3);
    ASSERT_TRUE(config.ok()) << config.status();
    EXPECT_TRUE(config->Validate().ok()) << preset << ": " << config->Validate();
    EXPECT_EQ(config->shop.seed, 3u);
  }
  EXPECT_THAT(std::string(PresetConfig("huge", 1).status().message()), HasSubstr("unknown preset 'huge'"));
}

TEST(SimConfig, UnknownKeysAndWrongTypesAreNamed) {
  SimConfig config = *PresetConfig("small", 1);
  const absl::Status unknown = ApplyConfigJson({{"etg", {{"fsp", 30}}}}, "my.json", &config);
  EXPECT_EQ(unknown.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(unknown.message()), HasSubstr("my.json: unknown key 'etg.fsp'"));
  EXPECT_THAT(std::string(unknown.message()), HasSubstr("video_fps"));
  EXPECT_THAT(std::string(ApplyConfigJson({{"colour", 1}}, "my.json", &config).message()), HasSubstr("unknown key 'colour'"));
  EXPECT_THAT(std::string(ApplyConfigJson({{"shop", {{"aisles", "two"}}}}, "my.json", &config).message()),
              HasSubstr("key 'shop.aisles'"));
  ASSERT_TRUE(ApplyConfigJson({{"seed", 9}, {"etg", {{"gaze_rate_hz", 120}}}}, "my.json", &config).ok());
  EXPECT_EQ(config.seed, 9u);
  EXPECT_EQ(config.shop.seed, 9u);
  EXPECT_EQ(config.etg.gaze_rate_hz, 120);
}

TEST(SimConfig, ImpossibleValuesAreRejectedBeforeRendering) {
  const auto with = [](nlohmann::json overrides) {
    SimConfig config = *PresetConfig("small", 1);
    EXPECT_TRUE(ApplyConfigJson(overrides, "c.json", &config).ok());
    return config.Validate();
  };
  EXPECT_THAT(std::string(with({{"shop", {{"room_length_m", -2}}}}).message()), HasSubstr("room_length_m"));
  EXPECT_THAT(std::string(with({{"scan", {{"rate_hz", 0}}}}).message()), HasSubstr("scan.rate_hz"));
  EXPECT_THAT(std::string(with({{"etg", {{"gaze_rate_hz", 500}}}}).message()), HasSubstr("gaze_rate_hz"));
  EXPECT_THAT(std::string(with({{"shop", {{"aisles", 5}}}}).message()), HasSubstr("room width"));
  EXPECT_THAT(std::string(with({{"etg", {{"targets", 0}}}}).message()), HasSubstr("targets"));
  EXPECT_THAT(std::string(with({{"etg", {{"gaze_noise_deg", -1}}}}).message()), HasSubstr("etg.gaze_noise_deg"));
  EXPECT_THAT(std::string(with({{"etg", {{"imu_accel_bias_g", -1}}}}).message()),
              HasSubstr("etg.imu_*: ImuOptions.accel_bias_g is -1"));
}

TEST(SimConfig, GazeErrorCanBeTurnedOff) {
  SimConfig config = *PresetConfig("small", 1);
  EXPECT_GT(config.etg.gaze_noise_deg, 0);  // the default models a real tracker
  ASSERT_TRUE(ApplyConfigJson({{"etg", {{"gaze_noise_deg", 0}, {"gaze_bias_yaw_deg", 0}, {"gaze_bias_pitch_deg", 0}}}},
                              "c.json", &config).ok());
  EXPECT_EQ(config.etg.gaze_noise_deg, 0);
  EXPECT_EQ(config.etg.gaze_bias_yaw_deg, 0);
  EXPECT_EQ(config.etg.gaze_bias_pitch_deg, 0);
  EXPECT_TRUE(config.Validate().ok());
}

TEST(ShopScene, SmallPresetHasShelvesRoisAndLookalikes) {
  const SimConfig config = *PresetConfig("small", 1);
  const auto scene = BuildShopScene(config.shop);
  ASSERT_TRUE(scene.ok()) << scene.status();
  EXPECT_GT(scene->rois.size(), 50u);
  EXPECT_EQ(scene->mesh.faces.size(), scene->mesh.face_roi.size());
  EXPECT_EQ(scene->mesh.vertices.size(), scene->mesh.uvs.size());
  int variants = 0;
  for (const SimRoi& roi : scene->rois) {
    EXPECT_GE(roi.id, 1);
    variants += roi.product.find("-variant") != std::string::npos;
    // Fronts face the aisle: all four corners share one y.
    EXPECT_FLOAT_EQ(roi.corners_world[0].y(), roi.corners_world[2].y());
  }
  EXPECT_GT(variants, 0);
  int roi_faces = 0;
  for (int roi : scene->mesh.face_roi) roi_faces += roi > 0;
  EXPECT_EQ(roi_faces, 2 * static_cast<int>(scene->rois.size()));  // two triangles per front
  // Deterministic for a seed.
  const auto again = BuildShopScene(config.shop);
  EXPECT_EQ(again->mesh.vertices, scene->mesh.vertices);
}

TEST(ShopScene, TextureFolderIsUsedWhenGiven) {
  testing::TempDir dir;
  EXPECT_EQ(LoadProductTextures(dir.path(), 4, 1).status().code(), absl::StatusCode::kNotFound);
  const auto generated = LoadProductTextures({}, 40, 1);
  ASSERT_TRUE(generated.ok());
  EXPECT_GE(generated->size(), 40u);
  A3D_REQUIRE_SHARED_DATA(products, "products/grocery_iconic");
  const auto photos = LoadProductTextures(products, 4, 1);
  ASSERT_TRUE(photos.ok());
  EXPECT_EQ(photos->front().first, "Alpro-Blueberry-Soyghurt_Iconic");
}

TEST(DepthModel, NoiseGrowsWithDepthAndHolesAppear) {
  DepthSensorOptions options;
  ASSERT_TRUE(options.Validate().ok());
  const auto spread_at = [&](float z) {
    cv::Mat depth(100, 100, CV_32F, cv::Scalar(z)), cos(100, 100, CV_32F, cv::Scalar(1.0f));
    const cv::Mat out = SimulateDepthSensor(depth, cos, options, 5);
    cv::Mat metres;
    out(cv::Rect(2, 2, 96, 96)).convertTo(metres, CV_64F, 1.0 / options.depth_scale);
    cv::Scalar mean, stddev;
    cv::meanStdDev(metres, mean, stddev);
    EXPECT_NEAR(mean[0], z, 0.01 + 0.01 * z * z);
    return stddev[0];
  };
  const double near = spread_at(1.0f), far = spread_at(3.5f);
  EXPECT_GT(far, 4 * near);  // sigma ~ a + b (z - 0.4)^2, plus coarser disparity steps far away
  cv::Mat depth(10, 10, CV_32F, cv::Scalar(2.0f)), cos(10, 10, CV_32F, cv::Scalar(0.05f));
  EXPECT_EQ(cv::countNonZero(SimulateDepthSensor(depth, cos, options, 1)), 0);  // grazing: no return
  depth.setTo(cv::Scalar(6.0f));
  cos.setTo(cv::Scalar(1.0f));
  EXPECT_EQ(cv::countNonZero(SimulateDepthSensor(depth, cos, options, 1)), 0);  // beyond range
}

TEST(RoiPolygons, HullOfVisiblePixelsAndOcclusion) {
  SceneMesh mesh;
  mesh.face_roi = {-1, 7, 7};
  cv::Mat ids(100, 100, CV_32S, cv::Scalar(0));
  ids(cv::Rect(20, 30, 40, 20)).setTo(cv::Scalar(1));  // ROI 7 on columns 20..59, rows 30..49
  ids(cv::Rect(50, 30, 10, 20)).setTo(cv::Scalar(0));  // its right quarter occluded
  const auto polygons = VisibleRoiPolygons(ids, mesh);
  ASSERT_EQ(polygons.count(7), 1u);
  EXPECT_NEAR(cv::contourArea(polygons.at(7)), 30.0 * 20.0, 1e-6);
}

}  // namespace
}  // namespace a3d::sim

namespace a3d::sim {
namespace {

TEST(SimConfig, WrittenConfigReadsBackToTheSameValues) {
  SimConfig config = *PresetConfig("small", 4);
  ASSERT_TRUE(ApplyConfigJson({{"etg", {{"video_fps", 12}}}, {"shop", {{"texture_dir", "/tmp/x"}}}}, "c", &config).ok());
  nlohmann::json written = ConfigToJson(config);
  EXPECT_EQ(written["preset"], "small");
  written.erase("preset");
  SimConfig reread = *PresetConfig("paper", 1);
  ASSERT_TRUE(ApplyConfigJson(written, "config.json", &reread).ok());
  nlohmann::json reread_json = ConfigToJson(reread);
  reread_json.erase("preset");  // the preset name is the only key a config cannot set
  EXPECT_EQ(reread_json, written);
  EXPECT_EQ(written["etg"]["video_fps"], 12);
  EXPECT_EQ(written["shop"]["texture_dir"], "/tmp/x");
}

}  // namespace
}  // namespace a3d::sim

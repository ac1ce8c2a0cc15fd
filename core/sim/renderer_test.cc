#include "core/sim/renderer.h"

#include <cmath>

#include <Eigen/Geometry>

#include "core/raycast/raycast_scene.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace a3d::sim {
namespace {

using ::testing::HasSubstr;

// A 65 x 49 pinhole with the optical axis through the centre of pixel (32, 24).
Camera SmallPinhole() { return Camera::Pinhole(65, 49, 50, 50, 32, 24); }

// 64 x 64 gradient texture with a uniform 8 x 8 block (BGR 40, 160, 220) at its centre.
cv::Mat TestTexture() {
  cv::Mat texture(64, 64, CV_8UC3);
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 64; ++x) texture.at<cv::Vec3b>(y, x) = cv::Vec3b(4 * x, 4 * y, 100);
  }
  texture(cv::Rect(28, 28, 8, 8)).setTo(cv::Scalar(40, 160, 220));
  return texture;
}

// Appends the quad x in [x0, x1], y in [y0, y1] at depth z, facing -z (the camera at the
// origin), UV = (column, row) fraction with rows growing with y (downwards in the image).
void AddQuad(float x0, float x1, float y0, float y1, float z, int material, SimScene* scene) {
  SceneMesh& mesh = scene->mesh;
  const int base = static_cast<int>(mesh.vertices.size());
  mesh.vertices.insert(mesh.vertices.end(), {{x0, y0, z}, {x1, y0, z}, {x1, y1, z}, {x0, y1, z}});
  mesh.uvs.insert(mesh.uvs.end(), {{0, 0}, {1, 0}, {1, 1}, {0, 1}});
  mesh.faces.insert(mesh.faces.end(), {{base, base + 2, base + 1}, {base, base + 3, base + 2}});
  mesh.face_material.insert(mesh.face_material.end(), 2, material);
  mesh.face_roi.insert(mesh.face_roi.end(), 2, -1);
}

// A 2.02 m square quad 2 m in front of the camera (edges a quarter pixel off pixel
// centres, columns and rows 6.75 .. 57.25): textured (material 0, full ambient, no lights,
// so the image shows the texture unchanged) or grey (material 1).
SimScene QuadScene(bool textured) {
  SimScene scene;
  scene.textures = {TestTexture()};
  scene.materials = {{"texture", {0.7f, 0.7f, 0.7f}, 0}, {"grey", {0.5f, 0.5f, 0.5f}, -1}};
  AddQuad(-1.01f, 1.01f, -1.01f, 1.01f, 2, textured ? 0 : 1, &scene);
  scene.ambient = 1.0f;
  return scene;
}

std::unique_ptr<Renderer> MakeRenderer(const SimScene& scene) {
  absl::StatusOr<std::unique_ptr<Renderer>> renderer = Renderer::Create(scene);
  EXPECT_TRUE(renderer.ok()) << renderer.status();
  return renderer.ok() ? std::move(*renderer) : nullptr;
}

uint8_t Srgb8(float linear) {
  const float s = linear <= 0.0031308f ? 12.92f * linear : 1.055f * std::pow(linear, 1 / 2.4f) - 0.055f;
  return static_cast<uint8_t>(std::lround(255 * s));
}

void ExpectColourNear(const cv::Vec3b& actual, const cv::Vec3b& expected, int tolerance) {
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(actual[c], expected[c], tolerance) << "channel " << c;
}

double MaxAbsDiff(const cv::Mat& a, const cv::Mat& b) { return cv::norm(a, b, cv::NORM_INF); }

TEST(RendererTest, CentrePixelShowsTextureCentreAtKnownDepth) {
  const auto renderer = MakeRenderer(QuadScene(true));
  ASSERT_NE(renderer, nullptr);
  const RenderedFrame frame = renderer->Render(SmallPinhole(), Rigid3d(), {});
  ASSERT_EQ(frame.colour_bgr.type(), CV_8UC3);
  ASSERT_EQ(frame.colour_bgr.size(), cv::Size(65, 49));
  ExpectColourNear(frame.colour_bgr.at<cv::Vec3b>(24, 32), {40, 160, 220}, 1);
  // z-depth (not range) is 2 m all over the plane.
  for (int x : {8, 20, 32, 56}) {
    EXPECT_NEAR(frame.depth_m.at<float>(24, x), 2.0f, 1e-4f) << x;
    EXPECT_NEAR(frame.depth_m.at<float>(2, x), 2.0f, 1e-4f) << x;
  }
  EXPECT_EQ(frame.depth_m.at<float>(24, 3), 0.0f);
  EXPECT_EQ(frame.face_id.at<int32_t>(24, 3), -1);
  EXPECT_EQ(frame.colour_bgr.at<cv::Vec3b>(24, 3), cv::Vec3b(0, 0, 0));
  // Face 0 is the upper-right triangle (x > y), face 1 the lower-left.
  EXPECT_EQ(frame.face_id.at<int32_t>(10, 50), 0);
  EXPECT_EQ(frame.face_id.at<int32_t>(40, 14), 1);
  const Eigen::Vector3f ray = SmallPinhole().PixelToRay({50, 10})->cast<float>();
  EXPECT_EQ(renderer->raycast_scene().Cast(Eigen::Vector3f::Zero(), ray).face_id, 0);
  EXPECT_NEAR(frame.cos_incidence.at<float>(24, 32), 1.0f, 1e-6f);
  const Eigen::Vector3d edge_ray = *SmallPinhole().PixelToRay({10, 24});
  EXPECT_NEAR(frame.cos_incidence.at<float>(24, 10), edge_ray.z(), 1e-5);
  EXPECT_EQ(frame.cos_incidence.at<float>(24, 3), 0.0f);
}

TEST(RendererTest, TextureAppearsUprightAndUnmirrored) {
  const auto renderer = MakeRenderer(QuadScene(true));
  ASSERT_NE(renderer, nullptr);
  const RenderedFrame frame = renderer->Render(SmallPinhole(), Rigid3d(), {});
  // Blue grows with the texture column (image x), green with the row (image y).
  const cv::Vec3b left = frame.colour_bgr.at<cv::Vec3b>(10, 12);
  const cv::Vec3b right = frame.colour_bgr.at<cv::Vec3b>(10, 52);
  const cv::Vec3b bottom = frame.colour_bgr.at<cv::Vec3b>(44, 12);
  EXPECT_GT(right[0], left[0] + 100);
  EXPECT_GT(bottom[1], left[1] + 100);
}

TEST(RendererTest, LambertianInverseSquareLight) {
  SimScene scene = QuadScene(false);
  scene.ambient = 0.1f;
  scene.lights = {{Eigen::Vector3f(0, 0, 0), 3.6f}};  // 3.6 / 2^2 + 0.1 = 1 at the centre
  const auto renderer = MakeRenderer(scene);
  ASSERT_NE(renderer, nullptr);
  const RenderedFrame frame = renderer->Render(SmallPinhole(), Rigid3d(), {});
  const uint8_t centre = Srgb8(0.5f);
  ExpectColourNear(frame.colour_bgr.at<cv::Vec3b>(24, 32), {centre, centre, centre}, 1);
  // Off-axis: cos / d^2 with d = 2 / cos: irradiance 3.6 cos^3 / 4 + 0.1.
  const float cosine = static_cast<float>(SmallPinhole().PixelToRay({52, 24})->z());
  const uint8_t side = Srgb8(0.5f * (3.6f * cosine * cosine * cosine / 4 + 0.1f));
  ExpectColourNear(frame.colour_bgr.at<cv::Vec3b>(24, 52), {side, side, side}, 1);
}

TEST(RendererTest, HardShadowsOnlyWhenAsked) {
  SimScene scene = QuadScene(false);
  scene.ambient = 0.1f;
  scene.lights = {{Eigen::Vector3f(3, 0, 0), 20.0f}};
  // The occluder's shadow on the quad covers x, y in [-0.4, 0.4] (pixels 32 +- 10, 24 +- 10).
  AddQuad(1.3f, 1.7f, -0.2f, 0.2f, 1, 1, &scene);  // out of view, between light and centre
  const auto renderer = MakeRenderer(scene);
  ASSERT_NE(renderer, nullptr);
  RenderOptions options;
  const cv::Vec3b lit = renderer->Render(SmallPinhole(), Rigid3d(), options).colour_bgr.at<cv::Vec3b>(24, 32);
  options.shadows = true;
  const RenderedFrame shadowed = renderer->Render(SmallPinhole(), Rigid3d(), options);
  const uint8_t ambient_only = Srgb8(0.5f * 0.1f);
  ExpectColourNear(shadowed.colour_bgr.at<cv::Vec3b>(24, 32), {ambient_only, ambient_only, ambient_only}, 1);
  EXPECT_GT(lit[0], ambient_only + 50);
  EXPECT_GT(shadowed.colour_bgr.at<cv::Vec3b>(24, 50)[0], ambient_only + 50);  // outside the shadow
}

TEST(RendererTest, CameraPoseMovesTheView) {
  // The same quad and camera moved together by a rigid transform render the same buffers.
  const Rigid3d world_from_camera(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized())),
      Eigen::Vector3d(4, -1, 1.5));
  SimScene moved = QuadScene(true);
  for (Eigen::Vector3f& v : moved.mesh.vertices) v = (world_from_camera * v.cast<double>()).cast<float>();
  const auto reference = MakeRenderer(QuadScene(true));
  const auto renderer = MakeRenderer(moved);
  ASSERT_NE(reference, nullptr);
  ASSERT_NE(renderer, nullptr);
  const RenderedFrame a = reference->Render(SmallPinhole(), Rigid3d(), {});
  const RenderedFrame b = renderer->Render(SmallPinhole(), world_from_camera, {});
  EXPECT_LT(MaxAbsDiff(a.depth_m, b.depth_m), 1e-4);
  for (int y = 0; y < 49; ++y) {
    for (int x = 0; x < 65; ++x) {
      if (x - 32 == y - 24) continue;  // on the shared diagonal either face may be hit
      EXPECT_EQ(a.face_id.at<int32_t>(y, x), b.face_id.at<int32_t>(y, x)) << x << "," << y;
    }
  }
  EXPECT_LE(MaxAbsDiff(a.colour_bgr, b.colour_bgr), 1);
}

TEST(RendererTest, MaxDepthCutsFarSurfaces) {
  const auto renderer = MakeRenderer(QuadScene(true));
  ASSERT_NE(renderer, nullptr);
  RenderOptions options;
  options.max_depth_m = 1.5f;
  const RenderedFrame frame = renderer->Render(SmallPinhole(), Rigid3d(), options);
  EXPECT_EQ(cv::countNonZero(frame.depth_m), 0);
  EXPECT_EQ(cv::countNonZero(frame.face_id >= 0), 0);
}

// Appends a red 6 cm square 2 m from the origin along `direction` (unit), facing the origin.
void AddMarker(const Eigen::Vector3d& direction, int material, SimScene* scene) {
  const Eigen::Vector3d centre = 2 * direction;
  const Eigen::Vector3d u = direction.cross(Eigen::Vector3d::UnitZ()).normalized() * 0.03;
  const Eigen::Vector3d v = direction.cross(u).normalized() * 0.03;
  SceneMesh& mesh = scene->mesh;
  const int base = static_cast<int>(mesh.vertices.size());
  for (const Eigen::Vector3d& corner : std::vector<Eigen::Vector3d>{
           centre - u - v, centre + u - v, centre + u + v, centre - u + v}) {
    mesh.vertices.push_back(corner.cast<float>());
    mesh.uvs.emplace_back(0, 0);
  }
  mesh.faces.insert(mesh.faces.end(), {{base, base + 1, base + 2}, {base, base + 2, base + 3}});
  mesh.face_material.insert(mesh.face_material.end(), 2, material);
}

// A wide fisheye: markers placed at large angles image where Camera::Project puts them.
TEST(RendererTest, FisheyeEdgePixelsMapWhereProjectSays) {
  Camera fisheye = Camera::Pinhole(200, 200, 60, 60, 99.5, 99.5);
  fisheye.model = CameraModelType::kOpenCvFisheye;
  fisheye.distortion = {0.05, -0.01, 0.002, -0.0005};
  SimScene scene = QuadScene(false);
  scene.mesh = SceneMesh();
  scene.materials.push_back({"marker", {1, 0, 0}, -1});  // material 2
  std::vector<Eigen::Vector3d> centres;
  for (const auto& [angle_deg, azimuth_deg] :
       std::vector<std::pair<double, double>>{{60, 0}, {75, 90}, {82, 180}, {70, 225}, {85, 300}}) {
    const double theta = angle_deg * M_PI / 180, phi = azimuth_deg * M_PI / 180;
    const Eigen::Vector3d direction(std::sin(theta) * std::cos(phi),
                                    std::sin(theta) * std::sin(phi), std::cos(theta));
    AddMarker(direction, 2, &scene);
    centres.push_back(2 * direction);
  }
  const auto renderer = MakeRenderer(scene);
  ASSERT_NE(renderer, nullptr);
  const RenderedFrame frame = renderer->Render(fisheye, Rigid3d(), {});
  for (int m = 0; m < static_cast<int>(centres.size()); ++m) {
    const std::optional<Eigen::Vector2d> pixel = fisheye.Project(centres[m]);
    ASSERT_TRUE(pixel && fisheye.IsInImage(*pixel)) << m;
    const int x = static_cast<int>(std::lround(pixel->x()));
    const int y = static_cast<int>(std::lround(pixel->y()));
    EXPECT_THAT(frame.face_id.at<int32_t>(y, x), ::testing::AnyOf(2 * m, 2 * m + 1)) << m;
    EXPECT_GT(frame.colour_bgr.at<cv::Vec3b>(y, x)[2], 200) << m;  // red
    // z of the pixel's own ray where it meets the marker plane (normal along centre).
    const Eigen::Vector3d ray = *fisheye.PixelToRay(Eigen::Vector2d(x, y));
    const Eigen::Vector3d normal = centres[m].normalized();
    const double z = ray.z() * 2 / ray.dot(normal);
    EXPECT_NEAR(frame.depth_m.at<float>(y, x), z, 1e-4) << m;
  }
  // The corners lie beyond the fold of the distortion curve: no ray, black.
  ASSERT_FALSE(fisheye.PixelToRay({0, 0}).has_value());
  EXPECT_EQ(frame.colour_bgr.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 0));
  EXPECT_EQ(frame.face_id.at<int32_t>(0, 0), -1);
}

TEST(RendererTest, SupersamplingChangesOnlyEdgePixels) {
  SimScene scene = QuadScene(false);
  scene.mesh = SceneMesh();
  // Edges 0.1 px from pixel centres (columns 8.1 and 57.9, rows 8.1 and 43.9), so 2 x 2
  // samples (at +-0.25 px) straddle them.
  AddQuad(-0.956f, 1.036f, -0.636f, 0.796f, 2, 1, &scene);
  const auto renderer = MakeRenderer(scene);
  ASSERT_NE(renderer, nullptr);
  RenderOptions options;
  const RenderedFrame one = renderer->Render(SmallPinhole(), Rigid3d(), options);
  options.supersampling = 2;
  const RenderedFrame two = renderer->Render(SmallPinhole(), Rigid3d(), options);
  EXPECT_EQ(MaxAbsDiff(one.depth_m, two.depth_m), 0);  // geometry from pixel centres
  int edge_pixels_changed = 0;
  for (int y = 1; y + 1 < 49; ++y) {
    for (int x = 1; x + 1 < 65; ++x) {
      cv::Mat neighbourhood = one.face_id(cv::Rect(x - 1, y - 1, 3, 3)) >= 0;
      const int covered = cv::countNonZero(neighbourhood);
      const bool interior = covered == 0 || covered == 9;
      const bool changed = one.colour_bgr.at<cv::Vec3b>(y, x) != two.colour_bgr.at<cv::Vec3b>(y, x);
      if (interior) {
        EXPECT_FALSE(changed) << x << "," << y;
      }
      edge_pixels_changed += changed;
    }
  }
  EXPECT_GT(edge_pixels_changed, 150);  // the quad outline is ~170 pixels long
}

TEST(RendererTest, OutputIsIndependentOfThreadCount) {
  SimScene scene = QuadScene(true);
  scene.lights = {{Eigen::Vector3f(0.5f, -0.5f, 0), 2.0f}};
  scene.ambient = 0.2f;
  const auto renderer = MakeRenderer(scene);
  ASSERT_NE(renderer, nullptr);
  RenderOptions options;
  options.supersampling = 3;
  options.shadows = true;
  options.threads = 1;
  const RenderedFrame serial = renderer->Render(SmallPinhole(), Rigid3d(), options);
  options.threads = 3;
  const RenderedFrame parallel = renderer->Render(SmallPinhole(), Rigid3d(), options);
  EXPECT_EQ(MaxAbsDiff(serial.colour_bgr, parallel.colour_bgr), 0);
  EXPECT_EQ(MaxAbsDiff(serial.depth_m, parallel.depth_m), 0);
  EXPECT_EQ(MaxAbsDiff(serial.cos_incidence, parallel.cos_incidence), 0);
}

TEST(RendererTest, CreateRejectsInconsistentScenes) {
  SimScene scene = QuadScene(true);
  scene.mesh.uvs.pop_back();
  EXPECT_THAT(std::string(Renderer::Create(scene).status().message()), HasSubstr("3 UVs for 4 vertices"));
  scene = QuadScene(true);
  scene.mesh.face_material[1] = 5;
  EXPECT_THAT(std::string(Renderer::Create(scene).status().message()), HasSubstr("face 1 has material 5"));
  scene = QuadScene(true);
  scene.textures[0] = cv::Mat(4, 4, CV_8UC1);
  EXPECT_THAT(std::string(Renderer::Create(scene).status().message()), HasSubstr("not CV_8UC3"));
  scene = QuadScene(true);
  scene.mesh.faces[0][2] = 9;
  EXPECT_THAT(std::string(Renderer::Create(scene).status().message()), HasSubstr("vertex index 9"));
}

TEST(RendererTest, OptionsValidate) {
  RenderOptions options;
  EXPECT_TRUE(options.Validate().ok());
  options.supersampling = 0;
  EXPECT_FALSE(options.Validate().ok());
  options = RenderOptions();
  options.max_depth_m = 0;
  EXPECT_FALSE(options.Validate().ok());
}

}  // namespace
}  // namespace a3d::sim

#pragma once
// A ray-casting renderer of a SimScene: the colour image a camera would see plus the ideal
// geometry buffers (z-depth, face id, incidence) that the depth-sensor model, the ROI
// polygons and the ground truth are made from. Rays come from Camera::PixelToRay, so
// pinhole, radial-tangential and fisheye cameras render with their real distortion.
//
// Shading: albedo from the face's material (bilinear texture lookup at the barycentric
// interpolation of the vertex UVs, u = column and v = row fraction of the texture image,
// texels converted from sRGB to linear first; else the material's albedo), Lambertian point
// lights with inverse-square falloff plus SimScene::ambient, optional hard shadows, encoded
// to 8-bit sRGB. Surfaces are two-sided. Output is deterministic (independent of threads).

#include <memory>

#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "core/camera/camera.h"
#include "core/geometry/rigid3.h"
#include "core/sim/scene.h"

namespace a3d {
class RaycastScene;
}  // namespace a3d

namespace a3d::sim {

struct RenderOptions {
  int supersampling = 1;     // n x n colour samples per pixel (anti-aliasing); 1..8
  bool shadows = false;      // hard shadows from every light (one shadow ray per light)
  float max_depth_m = 20;    // surfaces farther than this (z-depth) count as nothing hit
  int threads = 0;           // rows are shared among this many threads; 0 = hardware

  absl::Status Validate() const;
};

struct RenderedFrame {
  cv::Mat colour_bgr;     // CV_8UC3, sRGB; black where nothing is hit or no ray exists
  // The geometry buffers come from the ray through each pixel centre (never averaged):
  cv::Mat depth_m;        // CV_32F, z along the optical axis; 0 where nothing is hit (and
                          // for fisheye hits at or behind the image plane, z <= 0)
  cv::Mat face_id;        // CV_32S, index into SimScene::mesh.faces; -1 none
  cv::Mat cos_incidence;  // CV_32F, |cos| of the angle between the ray and the face normal;
                          // 0 none
};

class Renderer {
 public:
  // Checks the scene (one UV per vertex, one material per face, material and texture
  // indices in range, textures CV_8UC3) and builds its ray-casting scene. Textures are
  // shared with `scene` (cv::Mat reference counting), everything else is copied.
  static absl::StatusOr<std::unique_ptr<Renderer>> Create(const SimScene& scene);

  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Renders one frame. `camera` and `options` must be valid (Validate(); checked). Safe to
  // call from several threads. The camera-frame rays of the last few cameras are cached
  // (12 bytes per ray; (1 + n^2) rays per pixel for supersampling n > 1), so distorted
  // cameras pay for undistortion once.
  RenderedFrame Render(const Camera& camera, const Rigid3d& world_from_camera,
                       const RenderOptions& options) const;

  // The ray-casting scene of the mesh (face ids as in SimScene::mesh), for callers that
  // cast their own rays (gaze ground truth) without building a second BVH.
  const RaycastScene& raycast_scene() const;

 private:
  struct Impl;
  explicit Renderer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace a3d::sim

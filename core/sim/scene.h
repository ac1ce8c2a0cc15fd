#pragma once
// A procedurally built, textured shop-floor scene: the ground truth every later stage is
// measured against. World frame: metres, z up, floor at z = 0.

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace a3d::sim {

// A triangle mesh with per-vertex texture coordinates and per-face material and ROI ids.
struct SceneMesh {
  std::vector<Eigen::Vector3f> vertices;     // p_world, metres
  std::vector<Eigen::Vector2f> uvs;          // one per vertex, in [0, 1]^2 of the material texture
  std::vector<Eigen::Vector3i> faces;        // counter-clockwise seen from outside (normal = (b-a)x(c-a))
  std::vector<int> face_material;            // index into SimScene::materials
  std::vector<int> face_roi;                 // ROI id (SimRoi::id) or -1
};

struct Material {
  std::string name;
  Eigen::Vector3f albedo_rgb = {0.7f, 0.7f, 0.7f};  // used when texture < 0, linear [0, 1]
  int texture = -1;                                  // index into SimScene::textures or -1
};

// A region of interest: one product package front (a planar quad on the mesh).
struct SimRoi {
  int id = 0;                       // >= 1
  std::string name;                 // e.g. "Arla-Standard-Milk_03"
  std::string product;              // the reference image it shows, e.g. "Arla-Standard-Milk"
  int texture = -1;                 // its texture (also the reference image)
  Eigen::Vector3f corners_world[4]; // front face corners: bottom-left, bottom-right, top-right, top-left
};

struct PointLight {
  Eigen::Vector3f position_world;
  float intensity = 1.0f;           // relative
};

struct SimScene {
  SceneMesh mesh;
  std::vector<Material> materials;
  std::vector<cv::Mat> textures;    // CV_8UC3, BGR
  std::vector<std::string> texture_names;
  std::vector<SimRoi> rois;
  std::vector<PointLight> lights;
  float ambient = 0.35f;            // fraction of albedo seen without direct light
  Eigen::Vector3f bounds_min = Eigen::Vector3f::Zero();
  Eigen::Vector3f bounds_max = Eigen::Vector3f::Zero();
  // Walkable aisle centre lines (z = 0), for scanner and participant paths.
  std::vector<std::vector<Eigen::Vector2f>> aisle_paths;
};

}  // namespace a3d::sim

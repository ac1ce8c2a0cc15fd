# Embree stays PRIVATE: raycast_scene.h exposes only Eigen (pimpl).
a3d_module(NAME raycast
  SOURCES raycast_scene.cc
  PUBLIC_DEPS a3d_mesh
  PRIVATE_DEPS embree)

a3d_test(NAME raycast_test
  SOURCES raycast_scene_test.cc
  DEPS a3d_raycast)

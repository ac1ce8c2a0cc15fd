# Localization of scene-camera frames in a built model (issue 7): flow tracking, and a full
# search (SIFT, retrieval, PnP RANSAC through the scene camera's model) when it degrades.
a3d_module(NAME localization
  SOURCES localizer.cc sequence_localizer.cc
  PUBLIC_DEPS a3d_slam_model a3d_slam_optimization a3d_features a3d_camera a3d_geometry
  PRIVATE_DEPS opencv_core opencv_video)
# localizer_test is defined in core/CMakeLists.txt (it renders its scan with a3d_sim).

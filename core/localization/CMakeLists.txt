# Localization of scene-camera frames in a built model (issue 7): flow tracking, and a full
# search (SIFT, retrieval, PnP RANSAC through the scene camera's model) when it degrades.
a3d_module(NAME localization
  SOURCES localizer.cc guided_matching.cc sequence_localizer.cc mapless_tracks.cc inertial_fill.cc
  PUBLIC_DEPS a3d_capture a3d_slam_model a3d_slam_optimization a3d_features a3d_camera a3d_geometry opencv_core
  PRIVATE_DEPS opencv_imgproc opencv_video)
# localizer_test is defined in core/CMakeLists.txt (it renders its scan with a3d_sim).

a3d_test(NAME mapless_tracks_test
  SOURCES mapless_tracks_test.cc
  DEPS a3d_localization opencv_imgproc opencv_video)

a3d_test(NAME guided_matching_test
  SOURCES guided_matching_test.cc
  DEPS a3d_localization)

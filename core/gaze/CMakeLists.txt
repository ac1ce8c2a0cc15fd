# Gaze in 3D (issue 7, map-gaze): pose at each gaze sample's time, gaze rays cast into the
# mesh (Embree through core/raycast).
a3d_module(NAME gaze
  SOURCES gaze_mapping.cc fixations.cc saliency.cc
  PUBLIC_DEPS a3d_raycast a3d_fusion a3d_mesh a3d_capture a3d_scan a3d_camera a3d_geometry Eigen3::Eigen)
a3d_test(NAME gaze_test
  SOURCES gaze_mapping_test.cc fixations_test.cc saliency_test.cc
  DEPS a3d_gaze)

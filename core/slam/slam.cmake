# The model builder (included by CMakeLists.txt).
a3d_module(NAME slam
  SOURCES depth_odometry.cc frame_source.cc model_builder.cc
  PUBLIC_DEPS a3d_slam_model a3d_slam_optimization a3d_features a3d_scan a3d_util
  PRIVATE_DEPS opencv_core opencv_video opencv_calib3d)


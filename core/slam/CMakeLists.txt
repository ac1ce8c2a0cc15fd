# Model building: RGB-D SLAM with SIFT landmarks, local bundle adjustment, loop closure.
# Ceres and OpenCV stay PRIVATE.
# PnP RANSAC (OpenCV) sits here too: pose estimation for the builder and the localizer.
a3d_module(NAME slam_optimization
  SOURCES optimization.cc pnp.cc
  PUBLIC_DEPS a3d_geometry Eigen3::Eigen
  PRIVATE_DEPS Ceres::ceres opencv_core opencv_calib3d)

# The model (keyframes, landmarks, retrieval index, trajectory) and its folder format.
a3d_module(NAME slam_model
  SOURCES model_io.cc
  PUBLIC_DEPS a3d_features a3d_scan nlohmann_json::nlohmann_json)

a3d_test(NAME slam_optimization_test
  SOURCES optimization_test.cc pnp_test.cc
  DEPS a3d_slam_optimization a3d_camera)
if(TARGET slam_optimization_test)
  target_compile_definitions(slam_optimization_test PRIVATE
                             A3D_SLAM_TESTDATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/testdata")
endif()

a3d_test(NAME slam_model_io_test
  SOURCES model_io_test.cc
  DEPS a3d_slam_model)

# The model builder: tracking, keyframes, local BA, loop closure, depth odometry fallback.
a3d_module(NAME slam
  SOURCES depth_odometry.cc frame_source.cc model_builder.cc
  PUBLIC_DEPS a3d_slam_model a3d_slam_optimization a3d_features a3d_scan a3d_util
  PRIVATE_DEPS opencv_core opencv_video opencv_calib3d)
a3d_test(NAME slam_depth_odometry_test
  SOURCES depth_odometry_test.cc
  DEPS a3d_slam a3d_camera)

# slam_model_builder_test is defined in core/CMakeLists.txt (it needs a3d_sim and a3d_eval).

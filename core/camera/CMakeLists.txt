a3d_module(NAME camera
  SOURCES camera.cc
  PUBLIC_DEPS a3d_geometry)

# The tests compare against OpenCV's own projection functions, the reference implementation.
a3d_test(NAME camera_test
  SOURCES camera_test.cc
  DEPS a3d_camera opencv_core opencv_calib3d)

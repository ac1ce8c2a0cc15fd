a3d_module(NAME geometry
  SOURCES rigid3.cc pose_conventions.cc
  PUBLIC_DEPS a3d_util Eigen3::Eigen)

a3d_test(NAME geometry_test
  SOURCES geometry_test.cc
  DEPS a3d_geometry)

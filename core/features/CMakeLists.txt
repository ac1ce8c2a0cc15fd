# SIFT features with depth, descriptor matching, and the vocabulary tree / image database.
# OpenCV stays PRIVATE: the headers expose Eigen and plain buffers.
a3d_module(NAME features
  SOURCES features.cc vocabulary_tree.cc
  PUBLIC_DEPS a3d_util Eigen3::Eigen
  PRIVATE_DEPS opencv_core opencv_imgproc opencv_imgcodecs opencv_features2d)

a3d_test(NAME features_test
  SOURCES features_test.cc vocabulary_tree_test.cc
  DEPS a3d_features opencv_core opencv_imgproc opencv_imgcodecs)

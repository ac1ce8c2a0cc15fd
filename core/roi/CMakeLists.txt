# ROIs (issue 8): detection of the ROIs' reference images in the scan's video (detect-rois).
# OpenCV stays PRIVATE: the headers expose Eigen and plain buffers.
a3d_module(NAME roi_detection
  SOURCES roi_detection.cc
  PUBLIC_DEPS a3d_features a3d_util Eigen3::Eigen
  PRIVATE_DEPS opencv_core opencv_imgproc opencv_features2d opencv_flann opencv_calib3d)

a3d_test(NAME roi_detection_test
  SOURCES roi_detection_test.cc
  DEPS a3d_roi_detection opencv_core opencv_imgproc opencv_imgcodecs)

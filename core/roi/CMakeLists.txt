# ROIs (issue 8): the labs' ROI definitions (roi_definitions.json), and detection of the ROIs' reference images in the scan's video (detect-rois).
# OpenCV stays PRIVATE: the headers expose Eigen and plain buffers.
a3d_module(NAME roi_definitions
  SOURCES roi_definitions.cc
  PUBLIC_DEPS a3d_util
  PRIVATE_DEPS nlohmann_json::nlohmann_json)

a3d_module(NAME roi_detection
  SOURCES roi_detection.cc
  PUBLIC_DEPS a3d_features a3d_util Eigen3::Eigen
  PRIVATE_DEPS opencv_core opencv_imgproc opencv_features2d opencv_flann opencv_calib3d)

a3d_test(NAME roi_detection_test
  SOURCES roi_detection_test.cc roi_definitions_test.cc
  DEPS a3d_roi_detection a3d_roi_definitions opencv_core opencv_imgproc opencv_imgcodecs)

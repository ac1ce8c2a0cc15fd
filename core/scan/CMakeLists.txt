# nlohmann_json is PUBLIC because scan_summary.h and camera_json.h expose nlohmann types;
# OpenCV stays PRIVATE (only scan_summary.cc decodes images).
a3d_module(NAME scan
  SOURCES scan.cc scan_text.cc association.cc camera_json.cc tum_format.cc trajectory_log.cc
          image_folders.cc scan_reader.cc scan_summary.cc
  PUBLIC_DEPS a3d_camera nlohmann_json::nlohmann_json
  PRIVATE_DEPS opencv_core opencv_imgcodecs)

# The tests write small 8- and 16-bit PNGs with OpenCV to make synthetic depth images.
a3d_test(NAME scan_test
  SOURCES scan_text_test.cc association_test.cc camera_json_test.cc tum_format_test.cc
          trajectory_log_test.cc image_folders_test.cc scan_reader_test.cc
          scan_summary_test.cc scan_testing.cc
  DEPS a3d_scan opencv_core opencv_imgcodecs)

a3d_module(NAME capture
  SOURCES recording.cc recording_io.cc video_probe.cc recording_summary.cc
  PUBLIC_DEPS a3d_camera nlohmann_json::nlohmann_json
  PRIVATE_DEPS fmt::fmt opencv_core opencv_videoio)

a3d_test(NAME capture_test
  SOURCES recording_io_test.cc recording_summary_test.cc video_probe_test.cc
  DEPS a3d_capture opencv_core opencv_imgproc opencv_videoio)

a3d_module(NAME capture
  SOURCES recording.cc video_probe.cc
  PUBLIC_DEPS a3d_camera
  PRIVATE_DEPS nlohmann_json::nlohmann_json opencv_core opencv_videoio)

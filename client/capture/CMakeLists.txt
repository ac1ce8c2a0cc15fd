# client/capture: the device-side capture agent a3d-capture (docs/capture.md). Sources of
# capture messages (scan folder, ETG recording, OpenNI2 device or .oni file) and the
# streaming agent (backpressure, resume). OpenNI2 and OpenCV stay in the .cc files.
find_path(A3D_OPENNI2_INCLUDE_DIR openni2/OpenNI.h)
find_library(A3D_OPENNI2_LIBRARY OpenNI2)
if(NOT A3D_OPENNI2_INCLUDE_DIR OR NOT A3D_OPENNI2_LIBRARY)
  message(FATAL_ERROR "OpenNI2 not found (openni2/OpenNI.h, libOpenNI2): install Debian's libopenni2-dev "
                      "(deploy/install-deps.sh does)")
endif()

add_library(a3d_capture_agent STATIC
  gaze_proto.cc scan_folder_source.cc recording_source.cc openni_source.cc capture_agent.cc)
target_include_directories(a3d_capture_agent PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(a3d_capture_agent SYSTEM PRIVATE ${A3D_OPENNI2_INCLUDE_DIR})
target_link_libraries(a3d_capture_agent
  PUBLIC a3d_rpc a3d_scan a3d_importers a3d_capture
  PRIVATE ${A3D_OPENNI2_LIBRARY} ${CMAKE_DL_LIBS} opencv_core opencv_imgproc opencv_imgcodecs)
target_compile_options(a3d_capture_agent PRIVATE -Wall -Wextra -Wno-unused-parameter)

add_executable(a3d-capture a3d_capture_main.cc)
target_link_libraries(a3d-capture PRIVATE a3d_capture_agent CLI11::CLI11 fmt::fmt)

# Sources -> AssembleCapture round trips, the agent against an in-process fake
# CaptureService (drops and resumes), and the OpenNI2 paths that need no hardware.
a3d_test(NAME capture_agent_test
  SOURCES capture_test_data.cc capture_roundtrip_test.cc capture_agent_test.cc openni_source_test.cc
  DEPS a3d_capture_agent a3d_server_capture opencv_core opencv_imgcodecs)
if(A3D_BUILD_TESTS)
  target_include_directories(capture_agent_test SYSTEM PRIVATE ${A3D_OPENNI2_INCLUDE_DIR})
  target_link_libraries(capture_agent_test PRIVATE ${A3D_OPENNI2_LIBRARY})
  target_compile_definitions(capture_agent_test PRIVATE A3D_CAPTURE_BINARY="$<TARGET_FILE:a3d-capture>")
  add_dependencies(capture_agent_test a3d-capture)
endif()

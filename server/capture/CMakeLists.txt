# server/capture: checks of streamed capture messages and the assembly of a capture folder
# (TUM scan or neutral recording) from them. Pure: no gRPC server, no SQLite, no OpenCV.
add_library(a3d_server_capture STATIC capture_layout.cc capture_validation.cc capture_assembler.cc)
target_include_directories(a3d_server_capture PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(a3d_server_capture PUBLIC a3d_proto a3d_util PRIVATE a3d_scan a3d_capture)
target_compile_options(a3d_server_capture PRIVATE -Wall -Wextra -Wno-unused-parameter)

a3d_test(NAME server_capture_test SOURCES capture_assembler_test.cc DEPS a3d_server_capture a3d_scan a3d_capture)

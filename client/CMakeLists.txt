# client/: the user-facing command line (and, with the service, the capture agent).
add_library(a3d_client_commands STATIC inspect_command.cc import_command.cc)
target_include_directories(a3d_client_commands PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(a3d_client_commands PUBLIC a3d_importers a3d_scan PRIVATE fmt::fmt)

# The server commands of `a3d` (study, upload, job, stats, token, ...) over gRPC, and the
# whole command line as a function (a3d_cli.h) so tests run it in-process.
add_library(a3d_server_commands STATIC
  cli_args.cc cli_text.cc command_helpers.cc server_connection.cc
  access_commands.cc study_commands.cc upload_commands.cc job_commands.cc result_commands.cc roi_commands.cc)
target_include_directories(a3d_server_commands PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(a3d_server_commands PUBLIC a3d_rpc a3d_proto
  PRIVATE a3d_importers a3d_capture fmt::fmt nlohmann_json::nlohmann_json)
target_compile_options(a3d_server_commands PRIVATE -Wall -Wextra -Wno-unused-parameter)

add_library(a3d_cli STATIC a3d_cli.cc)
target_include_directories(a3d_cli PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(a3d_cli PUBLIC a3d_server_commands PRIVATE a3d_client_commands a3d_importers CLI11::CLI11)
target_compile_options(a3d_cli PRIVATE -Wall -Wextra -Wno-unused-parameter)

add_executable(a3d a3d_main.cc)
target_link_libraries(a3d PRIVATE a3d_cli a3d_util)

# Argument parsing, tables and progress bars; and the commands in-process against a fake
# gRPC server (StudyService, JobService, BlobService, AccessService, AnalyticsService).
a3d_test(NAME server_commands_test
  SOURCES cli_text_test.cc cli_args_test.cc server_commands_test.cc fake_a3d_server.cc
  DEPS a3d_cli a3d_util)

if(TARGET a3d_sim)
  add_executable(a3d-sim a3d_sim_main.cc)
  target_link_libraries(a3d-sim PRIVATE a3d_sim CLI11::CLI11)
endif()

add_executable(a3d-eval a3d_eval_main.cc)
target_link_libraries(a3d-eval PRIVATE a3d_eval CLI11::CLI11)

# The device-side capture agent (a3d-capture) and its library.
add_subdirectory(capture)

# client/: the user-facing command line (and, with the service, the capture agent).
add_library(a3d_client_commands STATIC inspect_command.cc import_command.cc)
target_include_directories(a3d_client_commands PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(a3d_client_commands PUBLIC a3d_importers a3d_scan PRIVATE fmt::fmt)

add_executable(a3d a3d_main.cc)
target_link_libraries(a3d PRIVATE a3d_client_commands CLI11::CLI11)

if(TARGET a3d_sim)
  add_executable(a3d-sim a3d_sim_main.cc)
  target_link_libraries(a3d-sim PRIVATE a3d_sim CLI11::CLI11)
endif()

add_executable(a3d-eval a3d_eval_main.cc)
target_link_libraries(a3d-eval PRIVATE a3d_eval CLI11::CLI11)

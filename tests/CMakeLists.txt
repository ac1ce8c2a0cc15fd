# Test support shared by unit tests (next to the code) and integration tests (here).
add_library(a3d_testing STATIC support/test_support.cc)
target_include_directories(a3d_testing PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(a3d_testing PUBLIC GTest::gtest)

# End-to-end tests of the a3d binary.
a3d_test(NAME cli_test SOURCES cli_inspect_test.cc DEPS nlohmann_json::nlohmann_json LABELS e2e)
if(A3D_BUILD_TESTS)
  target_compile_definitions(cli_test PRIVATE A3D_BINARY="$<TARGET_FILE:a3d>")
  add_dependencies(cli_test a3d)
endif()

# Minutes-long robustness sweep over truncated copies of the real samples (label "long",
# excluded from the default suite): ctest --test-dir build -L long
if(A3D_BUILD_TESTS)
  add_test(NAME truncation_sweep
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/truncation_sweep.sh $<TARGET_FILE:a3d> ${A3D_SHARED_DATA_DIR})
  set_tests_properties(truncation_sweep PROPERTIES LABELS long TIMEOUT 3600)
endif()

# End-to-end tests of the a3d-eval binary (its self-check on a small synthetic data set).
a3d_test(NAME eval_cli_test SOURCES eval_cli_test.cc ${PROJECT_SOURCE_DIR}/core/eval/eval_testing.cc
         DEPS a3d_eval LABELS e2e)
if(A3D_BUILD_TESTS)
  target_compile_definitions(eval_cli_test PRIVATE A3D_EVAL_BINARY="$<TARGET_FILE:a3d-eval>")
  add_dependencies(eval_cli_test a3d-eval)
endif()

# End-to-end: a3d-sim -> a3d inspect -> a3d-eval self-check on a tiny configuration.
if(TARGET a3d-sim AND TARGET a3d-eval)
  a3d_test(NAME sim_e2e_test SOURCES sim_e2e_test.cc DEPS nlohmann_json::nlohmann_json LABELS e2e)
  if(A3D_BUILD_TESTS)
    target_compile_definitions(sim_e2e_test PRIVATE A3D_BINARY="$<TARGET_FILE:a3d>"
      A3D_SIM_BINARY="$<TARGET_FILE:a3d-sim>" A3D_EVAL_BINARY="$<TARGET_FILE:a3d-eval>")
    add_dependencies(sim_e2e_test a3d a3d-sim a3d-eval)
  endif()
endif()

# End to end on loopback: a3d-server + two a3d-worker processes + a3d-capture replaying a
# tiny a3d-sim capture (failover, restart mid-upload, access control, bad uploads).
if(TARGET a3d-server AND TARGET a3d-worker AND TARGET a3d-capture AND TARGET a3d-sim)
  a3d_test(NAME service_e2e_test SOURCES service_e2e_test.cc
           DEPS a3d_rpc a3d_server_api a3d_eval nlohmann_json::nlohmann_json LABELS e2e)
  if(A3D_BUILD_TESTS)
    target_compile_definitions(service_e2e_test PRIVATE A3D_SERVER_BINARY="$<TARGET_FILE:a3d-server>"
      A3D_WORKER_BINARY="$<TARGET_FILE:a3d-worker>" A3D_CAPTURE_BINARY="$<TARGET_FILE:a3d-capture>"
      A3D_SIM_BINARY="$<TARGET_FILE:a3d-sim>" A3D_BINARY="$<TARGET_FILE:a3d>")
    add_dependencies(service_e2e_test a3d-server a3d-worker a3d-capture a3d-sim a3d)
  endif()
endif()

# The ROI jobs in one process: the real service and both front ends on loopback ports 0,
# the worker's lease loop with stand-in detect-rois / project-rois stages (what the job
# folders hold, the outputs the server records).
if(TARGET a3d_service AND TARGET a3d_worker_lib)
  a3d_test(NAME roi_jobs_e2e_test SOURCES roi_jobs_e2e_test.cc
           DEPS a3d_service a3d_server_api a3d_worker_lib a3d_rpc opencv_core opencv_imgcodecs
                nlohmann_json::nlohmann_json LABELS e2e)
endif()

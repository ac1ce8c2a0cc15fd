# workers/: job stages (pure functions of files) and a3d-worker, which runs them locally or
# leases them from a3d-server.
#   a3d_worker_stages  the stage registry and the stages; core only, no gRPC
#   a3d_worker_lib     the lease loop (gRPC), so tests can run it in-process
add_library(a3d_worker_stages STATIC
  stage.cc ingest_stage.cc build_model_stage.cc fuse_mesh_stage.cc ingest_scan.cc ingest_recording.cc thumbnails.cc
  localize_recording_stage.cc map_gaze_stage.cc study_saliency_stage.cc detect_rois_stage.cc project_rois_stage.cc
  roi_files.cc scan_frames.cc gaze_tables.cc pipeline.cc)
target_include_directories(a3d_worker_stages PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(a3d_worker_stages
  PUBLIC a3d_importers a3d_scan a3d_capture a3d_slam a3d_localization a3d_gaze a3d_roi_detection a3d_roi_definitions
         a3d_roi_projection a3d_roi_placement a3d_fusion a3d_eval a3d_util
         nlohmann_json::nlohmann_json
  PRIVATE opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio)
target_compile_options(a3d_worker_stages PRIVATE -Wall -Wextra -Wno-unused-parameter)

add_library(a3d_worker_lib STATIC lease_loop.cc job_runner.cc)
target_include_directories(a3d_worker_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(a3d_worker_lib PUBLIC a3d_worker_stages a3d_rpc)
target_compile_options(a3d_worker_lib PRIVATE -Wall -Wextra -Wno-unused-parameter)

add_executable(a3d-worker a3d_worker_main.cc)
target_link_libraries(a3d-worker PRIVATE a3d_worker_lib CLI11::CLI11 fmt::fmt)

# Stages on small generated scans and recordings (scan_testing.cc writes the scan images).
a3d_test(NAME worker_stages_test
  SOURCES ingest_stage_test.cc fuse_mesh_stage_test.cc map_gaze_stage_test.cc study_saliency_stage_test.cc
          detect_rois_stage_test.cc project_rois_stage_test.cc workers_testing.cc
          ${PROJECT_SOURCE_DIR}/core/scan/scan_testing.cc
  DEPS a3d_worker_stages a3d_eval opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio)

# localize-recording on the builder's revisit scan, which a3d_sim renders (a test-only link).
if(TARGET a3d_sim)
  a3d_test(NAME localize_recording_stage_test
    SOURCES localize_recording_stage_test.cc workers_testing.cc ${PROJECT_SOURCE_DIR}/core/slam/revisit_scan_testing.cc
            ${PROJECT_SOURCE_DIR}/core/scan/scan_testing.cc
    DEPS a3d_worker_stages a3d_sim opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio)
endif()

# The lease loop against an in-process fake server (proto/rpc/fake_services.h).
a3d_test(NAME worker_lease_test
  SOURCES lease_loop_test.cc workers_testing.cc ${PROJECT_SOURCE_DIR}/proto/rpc/fake_services.cc
          ${PROJECT_SOURCE_DIR}/core/scan/scan_testing.cc
  DEPS a3d_worker_lib opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio)

# `a3d-worker run all` on a tiny a3d-sim capture (a3d-sim is defined in client/, later).
if(TARGET a3d_sim)
  a3d_test(NAME worker_cli_test SOURCES worker_cli_test.cc DEPS nlohmann_json::nlohmann_json LABELS e2e)
  if(A3D_BUILD_TESTS)
    target_compile_definitions(worker_cli_test PRIVATE A3D_WORKER_BINARY="$<TARGET_FILE:a3d-worker>"
      A3D_SIM_BINARY="$<TARGET_FILE:a3d-sim>")
    add_dependencies(worker_cli_test a3d-worker a3d-sim)
  endif()
endif()

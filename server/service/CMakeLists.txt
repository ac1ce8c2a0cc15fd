# server/service: the one service layer (access control, studies, blobs and uploads, the job
# queue, capture sessions, results) over server/store.
add_library(a3d_service STATIC
  schema.cc service_impl.cc studies.cc blobs.cc jobs.cc job_inputs.cc capture_sessions.cc results.cc rois.cc model_rois.cc roi_files.cc)
target_include_directories(a3d_service PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(a3d_service
  PUBLIC a3d_proto a3d_server_store
  PRIVATE a3d_rpc a3d_server_capture a3d_eval_aoi a3d_scan a3d_util nlohmann_json::nlohmann_json)
target_compile_options(a3d_service PRIVATE -Wall -Wextra -Wno-unused-parameter)

a3d_test(NAME service_test SOURCES service_test.cc job_inputs_test.cc rois_test.cc roi_files_test.cc DEPS a3d_service a3d_rpc a3d_scan opencv_imgcodecs)

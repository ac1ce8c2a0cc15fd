# Benchmarks (Google Benchmark). Not part of ctest; run them and record medians in
# docs/benchmarks.md, e.g. build/bench/camera_bench --benchmark_repetitions=5.
find_package(benchmark REQUIRED)

function(a3d_benchmark name)
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE ${ARGN} benchmark::benchmark)
endfunction()

a3d_benchmark(camera_bench a3d_camera)
a3d_benchmark(recording_io_bench a3d_capture)
a3d_benchmark(raycast_bench a3d_raycast)
# a3d_sim is only defined once all of core/sim's inputs exist (see core/sim/CMakeLists.txt).
if(TARGET a3d_sim)
  a3d_benchmark(render_bench a3d_sim)
endif()

# The service in process (Service + ApiServer on loopback), timed by a plain JSON-printing
# harness rather than Google Benchmark: build-*/bench/service_bench [--repeats 5].
if(TARGET a3d_service AND TARGET a3d_server_api)
  add_executable(service_bench service_bench.cc)
  target_link_libraries(service_bench PRIVATE a3d_service a3d_server_api a3d_rpc a3d_util
                        CLI11::CLI11 nlohmann_json::nlohmann_json)
  target_compile_definitions(service_bench PRIVATE A3D_BUILD_TYPE="${CMAKE_BUILD_TYPE}")
endif()

# The model builder on one scan (fps per phase, map size, ATE against the scan's trajectory):
# build/bench/slam_bench --scan DIR [--reference TUM] [--repeats N]; JSON on stdout.
if(TARGET a3d_slam)
  add_executable(slam_bench slam_bench.cc)
  target_link_libraries(slam_bench PRIVATE a3d_slam a3d_eval CLI11::CLI11 nlohmann_json::nlohmann_json)
endif()

# The localizer on one ETG recording against a built model (issue 7):
# build/bench/localization_bench --model DIR --recording DIR [--no-tracking]; JSON on stdout.
if(TARGET a3d_localization)
  add_executable(localization_bench localization_bench.cc)
  target_link_libraries(localization_bench PRIVATE a3d_localization a3d_slam_model a3d_capture a3d_scan a3d_util
                        CLI11::CLI11 nlohmann_json::nlohmann_json opencv_core opencv_imgproc opencv_videoio)
  # Why full searches fail, frame by frame, with the true pose of a simulated recording.
  add_executable(localization_diagnose localization_diagnose.cc)
  target_link_libraries(localization_diagnose PRIVATE a3d_localization a3d_slam_model a3d_slam_optimization a3d_eval a3d_capture a3d_scan a3d_util
                        CLI11::CLI11 nlohmann_json::nlohmann_json opencv_core opencv_imgproc opencv_videoio)
endif()

# TSDF fusion on one scan (integration ms/frame, extraction, memory, distance to a peer or
# true mesh): build/bench/fusion_bench --scan DIR [...]; JSON on stdout. The Open3D peer is
# bench/fusion_peer.py (Debian's python3-open3d).
if(TARGET a3d_fusion)
  add_executable(fusion_bench fusion_bench.cc)
  target_link_libraries(fusion_bench PRIVATE a3d_fusion a3d_eval a3d_raycast a3d_scan CLI11::CLI11
                        nlohmann_json::nlohmann_json)
  # The free-space carve alone (ms per frame, cells), and the grid for an existing mesh:
  # build/bench/free_space_bench --scan DIR --trajectory TUM --out FILE; JSON on stdout.
  add_executable(free_space_bench free_space_bench.cc)
  target_link_libraries(free_space_bench PRIVATE a3d_fusion a3d_scan CLI11::CLI11 nlohmann_json::nlohmann_json)
endif()

# detect-rois' detector on a scan's HD video (issue 8): ms per frame, fps, index build.
# build/bench/roi_detection_bench --scan DIR --definitions FILE [--frames N] [--no-tilts]; JSON.
if(TARGET a3d_roi_detection)
  add_executable(roi_detection_bench roi_detection_bench.cc)
  target_link_libraries(roi_detection_bench PRIVATE a3d_roi_detection a3d_roi_definitions a3d_scan CLI11::CLI11
                        nlohmann_json::nlohmann_json)
endif()

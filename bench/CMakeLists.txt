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

cmake_minimum_required(VERSION 3.25)
# C is enabled because PCL's VTK targets need MPI::MPI_C (see docs/architecture.md, "Build").
project(Attention3D VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

option(A3D_BUILD_TESTS "Build unit and integration tests" ON)
option(A3D_BUILD_BENCHMARKS "Build benchmarks in bench/" ON)

# ---- Dependencies (all Debian 12 packages, installed by deploy/install-deps.sh) ----
find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(absl REQUIRED)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(TinyGLTF REQUIRED)  # fuse-mesh: glTF binary output (core/mesh/gltf_io.h)
find_package(CLI11 REQUIRED)
find_package(ZLIB REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs videoio video features2d calib3d)
find_package(Ceres REQUIRED)
find_package(embree 3 REQUIRED)
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(OpenSSL REQUIRED)   # SHA-256 (blob addresses) and TLS
# Debian 12 pitfall: PCL's config loads VTK, whose VTK::mpi target links MPI::MPI_C. Without
# this find_package(MPI) first, configure fails with "The link interface of target VTK::mpi
# contains MPI::MPI_C but the target was not found".
find_package(MPI REQUIRED COMPONENTS C)
find_package(PCL 1.12 REQUIRED COMPONENTS common)

include(cmake/a3d_module.cmake)

if(A3D_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

# Real public data (../shared/data) is never part of the repository; tests that need it skip
# when it is absent. A3D_SHARED_DATA in the environment overrides this default at run time.
set(A3D_SHARED_DATA_DIR "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "Shared real data")

# Layers, bottom to top. Each core module links only the modules listed before it.
add_subdirectory(core)
add_subdirectory(proto)
# Service layers, in dependency order: workers and server link core + proto; client links
# proto (and core for local commands). Each folder is added once it has a CMakeLists.txt.
foreach(layer workers server)
  if(layer IN_LIST A3D_SERVER_SKIP_PARTS)   # developers only, see server/CMakeLists.txt
    continue()
  endif()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${layer}/CMakeLists.txt)
    add_subdirectory(${layer})
  endif()
endforeach()
add_subdirectory(client)
if(A3D_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(A3D_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()

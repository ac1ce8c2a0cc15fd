# server/api: the two front ends of a3d-server (gRPC services and the REST/JSON server) over
# the one service layer (server/service/service.h), and ApiServer, which runs both.
#
# cpp-httplib: Debian's libcpp-httplib-dev ships a compiled library (libcpp-httplib.so) built
# with CPPHTTPLIB_OPENSSL_SUPPORT, CPPHTTPLIB_ZLIB_SUPPORT and CPPHTTPLIB_BROTLI_SUPPORT. The
# macros change class layouts (httplib::Request has an `ssl` member only with OpenSSL), so
# every user must be compiled with exactly the library's flags: they come from its pkg-config
# file (cpp-httplib.pc), never hand-written here.
find_package(PkgConfig REQUIRED)
pkg_check_modules(A3D_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

add_library(a3d_server_api STATIC
  api_server.cc
  grpc_services.cc
  json_mapping.cc
  request_metrics.cc
  rest_router.cc
  rest_routes.cc
  rest_server.cc
  status_mapping.cc)
target_include_directories(a3d_server_api PUBLIC ${PROJECT_SOURCE_DIR})
# The service interface is header-only from here: the front ends never link a3d_service, so
# they build and are tested against a fake before (and independently of) the real service.
target_link_libraries(a3d_server_api
  PUBLIC a3d_proto a3d_rpc a3d_util gRPC::grpc++ protobuf::libprotobuf PkgConfig::A3D_HTTPLIB
         Threads::Threads
  PRIVATE nlohmann_json::nlohmann_json OpenSSL::SSL OpenSSL::Crypto)
target_compile_options(a3d_server_api PRIVATE -Wall -Wextra -Wno-unused-parameter)

a3d_test(NAME server_api_test
  SOURCES api_test.cc api_grpc_test.cc api_rois_test.cc fake_service.cc
  DEPS a3d_server_api nlohmann_json::nlohmann_json)

# The a3d-server program itself (defined in server/CMakeLists.txt once the real service exists).
if(TARGET a3d_service AND EXISTS ${PROJECT_SOURCE_DIR}/server/a3d_server_main.cc)
  a3d_test(NAME server_main_test SOURCES server_main_test.cc
           DEPS PkgConfig::A3D_HTTPLIB nlohmann_json::nlohmann_json LABELS e2e)
  if(A3D_BUILD_TESTS)
    target_compile_definitions(server_main_test PRIVATE A3D_SERVER_BINARY="$<TARGET_FILE:a3d-server>")
    add_dependencies(server_main_test a3d-server)
  endif()
endif()

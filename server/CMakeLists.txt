# server/: a3d-server. store (SQLite + blob store) <- service (the one service layer) <- api
# (gRPC + REST front ends) <- the a3d-server program. Each part is added once it exists.
# A3D_SERVER_SKIP_PARTS (developers only) leaves parts out while they are being written.
foreach(part store capture service api)
  if(part IN_LIST A3D_SERVER_SKIP_PARTS)
    continue()
  endif()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt)
    add_subdirectory(${part})
  endif()
endforeach()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/a3d_server_main.cc AND TARGET a3d_server_api AND TARGET a3d_service)
  add_executable(a3d-server a3d_server_main.cc)
  target_link_libraries(a3d-server PRIVATE a3d_server_api a3d_service CLI11::CLI11)
endif()

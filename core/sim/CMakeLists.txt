# The synthetic capture generator (a3d-sim's library). Several files are written side by
# side (scene building, rendering, eye model, writers), so sources are globbed; every .cc
# that is not a test belongs to the library.
# Built once its lower modules exist (they land in the same change; this keeps every commit
# buildable).
if(NOT TARGET a3d_raycast OR NOT TARGET a3d_eval OR NOT EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/renderer.h)
  message(STATUS "core/sim: raycast, eval or renderer missing; a3d-sim not built")
  return()
endif()
file(GLOB A3D_SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
file(GLOB A3D_SIM_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
list(REMOVE_ITEM A3D_SIM_SOURCES ${A3D_SIM_TESTS})
if(A3D_SIM_SOURCES)
  a3d_module(NAME sim
    SOURCES ${A3D_SIM_SOURCES}
    PUBLIC_DEPS a3d_raycast a3d_mesh a3d_capture a3d_scan opencv_core
    PRIVATE_DEPS a3d_eval a3d_roi_definitions opencv_imgproc opencv_imgcodecs opencv_videoio nlohmann_json::nlohmann_json fmt::fmt)
endif()
if(A3D_SIM_TESTS)
  a3d_test(NAME sim_test SOURCES ${A3D_SIM_TESTS} DEPS a3d_sim opencv_imgproc opencv_imgcodecs)
endif()

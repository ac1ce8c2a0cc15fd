# core/: the pure algorithm library, one target per module, in this order (each links only
# earlier ones; see docs/architecture.md):
#   util -> geometry -> camera -> scan -> capture -> importers -> mesh -> raycast -> features ->
#   fusion -> slam -> localization -> gaze -> roi -> eval -> sim
foreach(module util geometry camera scan capture importers mesh raycast features fusion slam localization gaze roi eval sim)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()

# The model builder's test renders its scan with a3d_sim and scores it with a3d_eval, both
# later modules, so it is defined here (test-only links; the library order is unchanged).
if(TARGET a3d_slam AND TARGET a3d_sim)
  a3d_test(NAME slam_model_builder_test
    SOURCES slam/model_builder_test.cc slam/revisit_scan_testing.cc scan/scan_testing.cc
    DEPS a3d_slam a3d_sim a3d_eval opencv_core opencv_imgcodecs)
endif()
if(TARGET a3d_localization AND TARGET a3d_sim)
  a3d_test(NAME localizer_test
    SOURCES localization/localizer_test.cc slam/revisit_scan_testing.cc
    DEPS a3d_localization a3d_slam a3d_sim a3d_eval)
  # Drives the IMU fill with the simulator's IMU model (core/sim/imu_model.h).
  a3d_test(NAME inertial_fill_test
    SOURCES localization/inertial_fill_test.cc
    DEPS a3d_localization a3d_sim a3d_importers)
endif()

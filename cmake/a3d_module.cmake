# a3d_module(NAME <module> SOURCES ... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...])
# Defines library target a3d_<module> for core/<module>/. Headers are included as
# "core/<module>/<file>.h" from the repository root.
function(a3d_module)
  cmake_parse_arguments(ARG "" "NAME" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  set(target a3d_${ARG_NAME})
  add_library(${target} STATIC ${ARG_SOURCES})
  target_include_directories(${target} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(${target} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wno-unused-parameter)
endfunction()

# a3d_test(NAME <test> SOURCES ... DEPS ... [LABELS ...])
# One GoogleTest binary; each TEST becomes a ctest entry. Tests find shared data through
# the A3D_SHARED_DATA environment variable, defaulting to A3D_SHARED_DATA_DIR.
function(a3d_test)
  cmake_parse_arguments(ARG "" "NAME" "SOURCES;DEPS;LABELS" ${ARGN})
  if(NOT A3D_BUILD_TESTS)
    return()
  endif()
  add_executable(${ARG_NAME} ${ARG_SOURCES})
  target_link_libraries(${ARG_NAME} PRIVATE ${ARG_DEPS} a3d_testing GTest::gtest_main GTest::gmock)
  target_compile_options(${ARG_NAME} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  set(labels unit)
  if(ARG_LABELS)
    set(labels ${ARG_LABELS})
  endif()
  gtest_discover_tests(${ARG_NAME}
    PROPERTIES LABELS "${labels}"
    ENVIRONMENT "A3D_SHARED_DATA=${A3D_SHARED_DATA_DIR}"
    DISCOVERY_TIMEOUT 60)
endfunction()

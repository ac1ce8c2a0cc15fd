# Test support shared by unit tests (next to the code) and integration tests (here).
add_library(a3d_testing STATIC support/test_support.cc)
target_include_directories(a3d_testing PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(a3d_testing PUBLIC GTest::gtest)

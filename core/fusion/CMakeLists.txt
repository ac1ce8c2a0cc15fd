# Dense surface fusion: block TSDF volume with a memory budget, marching cubes, mesh
# clean-up (see tsdf_volume.h). Sources are globbed: every .cc that is not a test belongs
# to the library.
file(GLOB A3D_FUSION_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
file(GLOB A3D_FUSION_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
list(REMOVE_ITEM A3D_FUSION_SOURCES ${A3D_FUSION_TESTS})
if(NOT A3D_FUSION_SOURCES)
  return()
endif()
a3d_module(NAME fusion
  SOURCES ${A3D_FUSION_SOURCES}
  PUBLIC_DEPS a3d_features a3d_mesh a3d_camera a3d_geometry a3d_util absl::flat_hash_map)
if(A3D_FUSION_TESTS)
  a3d_test(NAME fusion_test SOURCES ${A3D_FUSION_TESTS} DEPS a3d_fusion a3d_mesh)
endif()

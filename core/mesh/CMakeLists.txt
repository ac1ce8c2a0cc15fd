a3d_module(NAME mesh
  SOURCES triangle_mesh.cc ply_format.cc ply_io.cc gltf_io.cc
  PUBLIC_DEPS a3d_util Eigen3::Eigen
  PRIVATE_DEPS TinyGLTF::TinyGLTF)

a3d_test(NAME mesh_test
  SOURCES triangle_mesh_test.cc ply_io_test.cc gltf_io_test.cc
  DEPS a3d_mesh)

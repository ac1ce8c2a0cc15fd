# proto/: the versioned API contract (attention3d.v1). Generated C++ (messages + gRPC stubs)
# is target a3d_proto, which only server/, workers/ and client/ may link; core/ never does.
find_program(A3D_GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)
set(A3D_PROTO_FILES common studies blobs jobs capture access analytics rois)
set(A3D_PROTO_SOURCES)
set(A3D_PROTO_GENERATED_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)
file(MAKE_DIRECTORY ${A3D_PROTO_GENERATED_DIR})
foreach(name ${A3D_PROTO_FILES})
  set(proto ${CMAKE_CURRENT_SOURCE_DIR}/attention3d/v1/${name}.proto)
  set(out ${A3D_PROTO_GENERATED_DIR}/attention3d/v1/${name})
  add_custom_command(
    OUTPUT ${out}.pb.cc ${out}.pb.h ${out}.grpc.pb.cc ${out}.grpc.pb.h
    COMMAND protobuf::protoc
      --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
      --cpp_out=${A3D_PROTO_GENERATED_DIR}
      --grpc_out=${A3D_PROTO_GENERATED_DIR}
      --plugin=protoc-gen-grpc=${A3D_GRPC_CPP_PLUGIN}
      ${proto}
    DEPENDS ${proto}
    COMMENT "protoc attention3d/v1/${name}.proto")
  list(APPEND A3D_PROTO_SOURCES ${out}.pb.cc ${out}.grpc.pb.cc)
endforeach()
add_library(a3d_proto STATIC ${A3D_PROTO_SOURCES})
target_include_directories(a3d_proto PUBLIC ${A3D_PROTO_GENERATED_DIR})
target_link_libraries(a3d_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)

a3d_test(NAME proto_test SOURCES proto_test.cc DEPS a3d_proto)

# proto/rpc: client-side gRPC plumbing shared by client/, workers/ (and the server's status
# mapping): channels, tokens, status conversion, blob and folder transfer.
add_library(a3d_rpc STATIC rpc/channel.cc rpc/blob_transfer.cc rpc/file_tree.cc rpc/transfer_retry.cc)
target_include_directories(a3d_rpc PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(a3d_rpc PUBLIC a3d_proto a3d_util)
target_compile_options(a3d_rpc PRIVATE -Wall -Wextra -Wno-unused-parameter)

# The transfer client against an in-memory fake BlobService (fake_services.h, test only).
a3d_test(NAME blob_transfer_test SOURCES rpc/blob_transfer_test.cc rpc/fake_services.cc DEPS a3d_rpc)

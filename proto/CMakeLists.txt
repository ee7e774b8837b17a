# Generated code only: messages and gRPC stubs for proto/cloudgi/v1/*.proto.
set(PROTO_FILES
  ${CMAKE_CURRENT_SOURCE_DIR}/cloudgi/v1/types.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/cloudgi/v1/blob.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/cloudgi/v1/scene.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/cloudgi/v1/bake.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/cloudgi/v1/worker.proto)
add_library(cloudgi_proto STATIC ${PROTO_FILES})
target_link_libraries(cloudgi_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
target_include_directories(cloudgi_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
set_target_properties(cloudgi_proto PROPERTIES POSITION_INDEPENDENT_CODE ON)
protobuf_generate(TARGET cloudgi_proto LANGUAGE cpp
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
get_target_property(GRPC_CPP_PLUGIN gRPC::grpc_cpp_plugin LOCATION)
protobuf_generate(TARGET cloudgi_proto LANGUAGE grpc
                  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
                  PLUGIN "protoc-gen-grpc=${GRPC_CPP_PLUGIN}"
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})

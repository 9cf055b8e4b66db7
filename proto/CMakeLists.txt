# The service contract, compiled into its own target (generated code stays here).
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)

add_library(dem_proto STATIC dem/v1/dem.proto grpc/health/v1/health.proto)
target_link_libraries(dem_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
target_include_directories(dem_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
set_target_properties(dem_proto PROPERTIES POSITION_INDEPENDENT_CODE ON)

protobuf_generate(TARGET dem_proto LANGUAGE cpp
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
protobuf_generate(TARGET dem_proto LANGUAGE grpc
                  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
                  PLUGIN "protoc-gen-grpc=\$<TARGET_FILE:gRPC::grpc_cpp_plugin>"
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})

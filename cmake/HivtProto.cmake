# hivt_add_proto_library(target ROOT dir PROTOS a.proto ...): protoc + grpc_cpp_plugin into a
# static library (alias hivt::<target>). Generated code gets no warning flags of ours.
find_program(HIVT_GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)
function(hivt_add_proto_library target)
  cmake_parse_arguments(ARG "" "ROOT" "PROTOS" ${ARGN})
  set(out ${CMAKE_CURRENT_BINARY_DIR}/gen_${target})
  file(MAKE_DIRECTORY ${out})
  set(sources)
  foreach(proto ${ARG_PROTOS})
    string(REGEX REPLACE "\\.proto$" "" stem ${proto})
    set(outputs ${out}/${stem}.pb.cc ${out}/${stem}.pb.h ${out}/${stem}.grpc.pb.cc
                ${out}/${stem}.grpc.pb.h)
    add_custom_command(
      OUTPUT ${outputs}
      COMMAND protobuf::protoc --proto_path=${ARG_ROOT} --cpp_out=${out} --grpc_out=${out}
              --plugin=protoc-gen-grpc=${HIVT_GRPC_CPP_PLUGIN} ${proto}
      DEPENDS ${ARG_ROOT}/${proto}
      WORKING_DIRECTORY ${ARG_ROOT}
      COMMENT "protoc ${proto}")
    list(APPEND sources ${out}/${stem}.pb.cc ${out}/${stem}.grpc.pb.cc)
  endforeach()
  add_library(hivt_${target} STATIC ${sources})
  add_library(hivt::${target} ALIAS hivt_${target})
  target_include_directories(hivt_${target} SYSTEM PUBLIC ${out})
  target_link_libraries(hivt_${target} PUBLIC protobuf::libprotobuf gRPC::grpc++)
endfunction()

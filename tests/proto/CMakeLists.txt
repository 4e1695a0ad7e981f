# Wire compatibility of hivt.v1 (docs/api.md §9): the current protos against a frozen copy of the
# first released contract (baseline_v1/), both as descriptor sets that protoc writes at build time.
# Each set is prediction_service.proto with --include_imports, which reaches every baseline file;
# protoc writes a depfile for one input only, and the depfile rebuilds a set when an import changes.
function(hivt_proto_descriptor_set name root)
  set(output ${CMAKE_CURRENT_BINARY_DIR}/${name}.binpb)
  add_custom_command(
    OUTPUT ${output}
    COMMAND protobuf::protoc --proto_path=${root} --include_imports --descriptor_set_out=${output}
            --dependency_out=${output}.d hivt/v1/prediction_service.proto
    DEPENDS ${root}/hivt/v1/prediction_service.proto
    DEPFILE ${output}.d
    WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
    COMMENT "protoc descriptor set ${name}")
  set(${name}_descriptor_set ${output} PARENT_SCOPE)
endfunction()
hivt_proto_descriptor_set(baseline_v1 ${CMAKE_CURRENT_SOURCE_DIR}/baseline_v1)
hivt_proto_descriptor_set(current ${PROJECT_SOURCE_DIR}/proto)
add_custom_target(hivt_proto_descriptor_sets
                  DEPENDS ${baseline_v1_descriptor_set} ${current_descriptor_set})

hivt_add_test(hivt_proto_test
  SOURCES compat_test.cc
  DEPS hivt::proto absl::strings)
add_dependencies(hivt_proto_test hivt_proto_descriptor_sets)
target_compile_definitions(hivt_proto_test PRIVATE
  HIVT_BASELINE_DESCRIPTOR_SET="${baseline_v1_descriptor_set}"
  HIVT_CURRENT_DESCRIPTOR_SET="${current_descriptor_set}")

# The Python client: the package hivt_client in this folder, over hivt.v1 stubs that protoc and
# grpc_python_plugin (Debian's protobuf-compiler-grpc) generate into the build tree, so that no
# generated file is committed and the stubs always match proto/. Callers put both folders on
# PYTHONPATH: the target's HIVT_PYTHONPATH property lists them (tests/client reads it).
find_program(HIVT_GRPC_PYTHON_PLUGIN grpc_python_plugin REQUIRED)

set(proto_root ${PROJECT_SOURCE_DIR}/proto)
set(stubs_dir ${CMAKE_BINARY_DIR}/python)
set(protos hivt/v1/scene.proto hivt/v1/forecast.proto hivt/v1/session.proto
           hivt/v1/prediction_service.proto)
# grpc_python_plugin writes a *_pb2_grpc.py for every file, with or without services.
set(outputs ${stubs_dir}/hivt/__init__.py ${stubs_dir}/hivt/v1/__init__.py)
set(sources)
foreach(proto ${protos})
  string(REGEX REPLACE "\\.proto$" "" stem ${proto})
  list(APPEND outputs ${stubs_dir}/${stem}_pb2.py ${stubs_dir}/${stem}_pb2.pyi
       ${stubs_dir}/${stem}_pb2_grpc.py)
  list(APPEND sources ${proto_root}/${proto})
endforeach()

add_custom_command(
  OUTPUT ${outputs}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${stubs_dir}/hivt/v1
  COMMAND protobuf::protoc --proto_path=${proto_root} --python_out=${stubs_dir}
          --pyi_out=${stubs_dir} --grpc_python_out=${stubs_dir}
          --plugin=protoc-gen-grpc_python=${HIVT_GRPC_PYTHON_PLUGIN} ${protos}
  COMMAND ${CMAKE_COMMAND} -E touch ${stubs_dir}/hivt/__init__.py ${stubs_dir}/hivt/v1/__init__.py
  DEPENDS ${sources}
  WORKING_DIRECTORY ${proto_root}
  COMMENT "protoc: Python stubs of hivt.v1")
# In ALL, so that a plain build leaves the stubs the Python tests import.
add_custom_target(hivt_python_stubs ALL DEPENDS ${outputs})
set_property(TARGET hivt_python_stubs PROPERTY HIVT_PYTHONPATH
             "${stubs_dir}:${CMAKE_CURRENT_SOURCE_DIR}")

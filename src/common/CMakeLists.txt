hivt_add_library(common
  SOURCES error_reason.cc paths.cc
  PUBLIC_DEPS absl::status absl::statusor absl::strings)
target_compile_definitions(hivt_common PRIVATE HIVT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

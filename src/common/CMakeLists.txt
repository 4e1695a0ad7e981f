hivt_add_library(common
  SOURCES atomic_file.cc clock.cc config_reader.cc csv.cc error_reason.cc heap.cc paths.cc
          region_name.cc sha256.cc shortest_decimal.cc xml_escape.cc
  PUBLIC_DEPS absl::status absl::statusor absl::strings absl::time absl::synchronization
              absl::function_ref absl::span
  PRIVATE_DEPS yaml-cpp OpenSSL::Crypto Csv::Csv)
target_compile_definitions(hivt_common PRIVATE HIVT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                   HIVT_ASSETS_DIR="${HIVT_ASSETS_DIR}")

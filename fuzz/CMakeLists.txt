# Fuzz targets, one per input surface (docs/reliability.md). With HIVT_FUZZ=ON (clang,
# scripts/fuzz.sh) they are libFuzzer binaries; otherwise replay binaries. Either way ctest runs
# each over its regression corpus (corpus/<target>/, every input that once failed) and its seeds
# (real files of the repository, and the small excerpts of them in seeds/<target>/ that
# scripts/fuzz.sh starts from).
option(HIVT_FUZZ "Build the fuzz targets for libFuzzer (clang)" OFF)

function(hivt_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;DEFINITIONS;SEEDS;FIXTURE" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/src)
  target_compile_definitions(${name} PRIVATE ${ARG_DEFINITIONS})
  hivt_set_warnings(${name})
  set(replay_flags "")
  if(HIVT_FUZZ)
    target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
    set(replay_flags -runs=0)  # run the given inputs, do not fuzz
  else()
    target_sources(${name} PRIVATE replay_main.cc)
  endif()
  if(HIVT_BUILD_TESTS)
    add_test(NAME ${name}.corpus
             COMMAND ${name} ${replay_flags} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name} ${ARG_SEEDS})
    set_tests_properties(${name}.corpus PROPERTIES LABELS fuzz)
    if(ARG_FIXTURE)
      set_tests_properties(${name}.corpus PROPERTIES FIXTURES_REQUIRED ${ARG_FIXTURE})
    endif()
  endif()
endfunction()

file(GLOB hivt_seed_scenarios CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/data/scenes/*/scenario.csv)
file(GLOB hivt_seed_hd_maps CONFIGURE_DEPENDS
     ${PROJECT_SOURCE_DIR}/data/scenes/*/log_map_archive_*.json)
file(GLOB hivt_seed_osm_xml CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/data/osm/*.osm
     ${PROJECT_SOURCE_DIR}/tests/data/osm/*.osm)
file(GLOB hivt_seed_osm_pbf CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/data/osm/*.osm.pbf
     ${PROJECT_SOURCE_DIR}/tests/data/osm/*.osm.pbf)
file(GLOB hivt_seed_lanelet2 CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/data/lanelet2/*.osm)

# The predict seeds are requests made from the bundled scenes at test time.
add_executable(make_predict_seeds make_predict_seeds.cc)
target_link_libraries(make_predict_seeds PRIVATE hivt::client_support hivt::proto hivt::scene)
hivt_set_warnings(make_predict_seeds)
set(hivt_predict_seeds ${CMAKE_CURRENT_BINARY_DIR}/seeds/predict_request)
if(HIVT_BUILD_TESTS)
  add_test(NAME make_predict_seeds
           COMMAND make_predict_seeds ${PROJECT_SOURCE_DIR}/data/scenes ${hivt_predict_seeds})
  set_tests_properties(make_predict_seeds PROPERTIES FIXTURES_SETUP predict_seeds LABELS fuzz)
endif()

hivt_add_fuzzer(predict_request_fuzzer
  SOURCES predict_request_fuzzer.cc
  DEPS hivt::service hivt::features hivt::map hivt::proto
  SEEDS ${hivt_predict_seeds}
  FIXTURE predict_seeds)
hivt_add_fuzzer(predict_bytes_fuzzer
  SOURCES predict_bytes_fuzzer.cc
  DEPS hivt::service hivt::proto gRPC::grpc++
  SEEDS ${hivt_predict_seeds}
  FIXTURE predict_seeds)
hivt_add_fuzzer(hd_map_json_fuzzer
  SOURCES hd_map_json_fuzzer.cc
  DEPS hivt::map
  SEEDS ${CMAKE_CURRENT_SOURCE_DIR}/seeds/hd_map_json_fuzzer ${hivt_seed_hd_maps})
hivt_add_fuzzer(hd_map_prepare_fuzzer
  SOURCES hd_map_prepare_fuzzer.cc
  DEPS hivt::features hivt::map hivt::scene hivt::common
  SEEDS ${CMAKE_CURRENT_SOURCE_DIR}/seeds/hd_map_json_fuzzer ${hivt_seed_hd_maps})
hivt_add_fuzzer(osm_xml_fuzzer
  SOURCES osm_file_fuzzer.cc
  DEPS hivt::map hivt::geo
  DEFINITIONS HIVT_FUZZ_OSM_SUFFIX=".osm"
  SEEDS ${CMAKE_CURRENT_SOURCE_DIR}/seeds/osm_xml_fuzzer ${hivt_seed_osm_xml})
hivt_add_fuzzer(osm_pbf_fuzzer
  SOURCES osm_file_fuzzer.cc
  DEPS hivt::map hivt::geo
  DEFINITIONS HIVT_FUZZ_OSM_SUFFIX=".osm.pbf"
  SEEDS ${CMAKE_CURRENT_SOURCE_DIR}/seeds/osm_pbf_fuzzer ${hivt_seed_osm_pbf})
hivt_add_fuzzer(lanelet2_fuzzer
  SOURCES lanelet2_fuzzer.cc
  DEPS hivt::map hivt::geo
  SEEDS ${CMAKE_CURRENT_SOURCE_DIR}/seeds/lanelet2_fuzzer ${hivt_seed_lanelet2})
hivt_add_fuzzer(scenario_csv_fuzzer
  SOURCES scenario_csv_fuzzer.cc
  DEPS hivt::scene
  SEEDS ${CMAKE_CURRENT_SOURCE_DIR}/seeds/scenario_csv_fuzzer ${hivt_seed_scenarios})
hivt_add_fuzzer(tiled_lane_store_fuzzer
  SOURCES tiled_lane_store_fuzzer.cc
  DEPS hivt::map
  SEEDS ${CMAKE_CURRENT_SOURCE_DIR}/seeds/tiled_lane_store_fuzzer)

# hivt_map_test: the HD map loader, lane index and HD map store; the OSM loader's tests on their own
# line.
set(hivt_map_hd_test_sources hd_map_loader_test.cc lane_index_test.cc hd_map_store_test.cc
                             lanelet2_map_test.cc)
set(hivt_map_osm_test_sources osm_test_support.cc osm_loader_test.cc osm_lanes_test.cc osm_parity_test.cc
                              osm_region_test.cc region_area_test.cc region_cache_test.cc)
set(hivt_map_tiled_test_sources tiled_lane_store_test.cc)
hivt_add_test(hivt_map_test
  SOURCES ${hivt_map_hd_test_sources} ${hivt_map_osm_test_sources} ${hivt_map_tiled_test_sources}
  DEPS hivt::map hivt::common absl::synchronization
  LABEL unit)

# hivt_map_cli_test: the hivt-map binary (tools/map) end to end, its AV2 -> Lanelet2 conversion and
# the parity of the Lanelet2 lanes with the HD ones.
hivt_add_test(hivt_map_cli_test
  SOURCES map_cli_test.cc lanelet2_from_av2_test.cc lanelet2_parity_test.cc
  DEPS hivt::map_tool hivt::map hivt::scene hivt::common Osmium::Osmium nlohmann_json::nlohmann_json
  LABEL unit)
add_dependencies(hivt_map_cli_test hivt-map)
target_compile_definitions(hivt_map_cli_test PRIVATE HIVT_MAP_BINARY="$<TARGET_FILE:hivt-map>")

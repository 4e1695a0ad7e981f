# HD map (AV2 JSON, Lanelet2) sources; OSM (libosmium) sources. Both produce map::LanePolyline.
set(hivt_map_hd_sources hd_map_loader.cc lane_polyline.cc lane_index.cc hd_map_store.cc
                        lanelet2_map.cc)
set(hivt_map_osm_sources osm_loader.cc osm_lanes.cc osm_region.cc region_area.cc region_cache.cc)
# Tiled lane stores: country-scale OSM regions on disk, memory-mapped by tile.
set(hivt_map_tiled_sources tiled_lane_store.cc tiled_lane_store_builder.cc
                           tiled_lane_store_format.cc)
hivt_add_library(map
  SOURCES ${hivt_map_hd_sources} ${hivt_map_osm_sources} ${hivt_map_tiled_sources}
  PUBLIC_DEPS hivt::geo hivt::common
  PRIVATE_DEPS nlohmann_json::nlohmann_json Osmium::Osmium absl::synchronization absl::hash)
# libosmium 2.18's XML coordinate parser multiplies by 10 per exponent digit before its range
# check, a signed overflow on input such as lon="1e99999" (fuzz/corpus/osm_xml_fuzzer); the value
# is then rejected (fuzz/corpus/lanelet2_fuzzer too). Its template is instantiated in the two
# readers, so sanitizer builds skip that one check there.
if(HIVT_SANITIZE MATCHES "undefined")
  set_source_files_properties(osm_loader.cc lanelet2_map.cc PROPERTIES COMPILE_OPTIONS
                              -fno-sanitize=signed-integer-overflow)
endif()

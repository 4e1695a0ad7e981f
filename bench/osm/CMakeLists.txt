# osm_bench: OSM load + lane features vs `osmium cat`, memory per kept node, radius queries.
add_executable(osm_bench osm_bench.cc)
target_link_libraries(osm_bench PRIVATE hivt::map hivt::geo hivt::common benchmark::benchmark)
target_include_directories(osm_bench PRIVATE ${PROJECT_SOURCE_DIR}/src)
hivt_set_warnings(osm_bench)
# synth_osm_extract: a synthetic country-scale street grid as .osm.pbf; tiled_store_bench: a
# tiled lane store of an extract (build vs osmium cat, lookups, memory). Not run in CI.
add_executable(synth_osm_extract synth_osm_extract.cc)
target_link_libraries(synth_osm_extract PRIVATE Osmium::Osmium)
hivt_set_warnings(synth_osm_extract)
add_executable(tiled_store_bench tiled_store_bench.cc)
target_link_libraries(tiled_store_bench PRIVATE hivt::map hivt::geo hivt::common)
target_include_directories(tiled_store_bench PRIVATE ${PROJECT_SOURCE_DIR}/src)
hivt_set_warnings(tiled_store_bench)

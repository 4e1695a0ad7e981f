# osm_bench: OSM load + lane features vs `osmium cat`, memory per kept node, radius queries.
add_executable(osm_bench osm_bench.cc)
target_link_libraries(osm_bench PRIVATE hivt::map hivt::geo hivt::common benchmark::benchmark)
target_include_directories(osm_bench PRIVATE ${PROJECT_SOURCE_DIR}/src)
hivt_set_warnings(osm_bench)

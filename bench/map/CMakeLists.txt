# lanelet2_bench: Lanelet2 map loads, and a scene's Lanelet2 lane features (map lookup +
# preprocessing, as the server prepares a scene) against its HD ones and the served HiVT-64 forward.
add_executable(lanelet2_bench lanelet2_bench.cc)
target_link_libraries(lanelet2_bench PRIVATE hivt::serving hivt::map_tool hivt::features
  hivt::model hivt::map hivt::scene hivt::geo hivt::common benchmark::benchmark)
hivt_set_warnings(lanelet2_bench)

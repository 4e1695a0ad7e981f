# hivt-map: builds tiled lane stores of OSM extracts (map::TiledLaneStore) and prints their
# headers. main.cc is flags and output.
add_executable(hivt-map main.cc)
target_link_libraries(hivt-map PRIVATE hivt::map hivt::geo hivt::common CLI11::CLI11)
hivt_set_warnings(hivt-map)

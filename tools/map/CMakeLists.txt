# hivt-map: builds tiled lane stores of OSM extracts (map::TiledLaneStore), prints their headers and
# converts AV2 log maps to Lanelet2. The conversion is in hivt::map_tool (also linked by tests/map);
# main.cc is flags and output.
hivt_add_library(map_tool
  SOURCES lanelet2_from_av2.cc
  PUBLIC_DEPS hivt::map hivt::geo hivt::common)
# Includes read "map/lanelet2_from_av2.h", rooted at tools/.
target_include_directories(hivt_map_tool PUBLIC ${PROJECT_SOURCE_DIR}/tools)

add_executable(hivt-map main.cc)
target_link_libraries(hivt-map PRIVATE hivt::map_tool hivt::map hivt::geo hivt::common CLI11::CLI11)
hivt_set_warnings(hivt-map)

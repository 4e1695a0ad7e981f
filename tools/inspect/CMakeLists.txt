# hivt-inspect: shows what the model sees. The work is in hivt::inspect (also linked by
# tests/inspect), which only calls the server's libraries: scenario reading, HD / OSM / Lanelet2
# maps, preprocessing, and the model's own agent-agent graph. main.cc is flags only.
hivt_add_library(inspect
  SOURCES scene_source.cc reference_writer.cc compare.cc scene_svg.cc lanelet2_inspect.cc
  PUBLIC_DEPS hivt::features hivt::map hivt::geo hivt::scene hivt::common
  PRIVATE_DEPS hivt::model nlohmann_json::nlohmann_json)
# Includes read "inspect/...", rooted at tools/.
target_include_directories(hivt_inspect PUBLIC ${PROJECT_SOURCE_DIR}/tools)

add_executable(hivt-inspect main.cc)
target_link_libraries(hivt-inspect PRIVATE hivt::inspect hivt::model CLI11::CLI11)
target_compile_definitions(hivt-inspect PRIVATE HIVT_VERSION="${PROJECT_VERSION}")
hivt_set_warnings(hivt-inspect)

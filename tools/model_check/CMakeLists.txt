# hivt-model-check: runs one reference fixture directory through hivt::model and compares.
add_executable(hivt-model-check main.cc)
target_link_libraries(hivt-model-check PRIVATE hivt::model CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(hivt-model-check PRIVATE HIVT_VERSION="${PROJECT_VERSION}")
hivt_set_warnings(hivt-model-check)

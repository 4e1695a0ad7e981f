# hivt-train: the training loop is hivt::training; scenes are found, read and preprocessed on
# their maps by the server's own library calls and options (scene/scene_dir.h, map loaders,
# PreprocessScene). main.cc is flags and files.
add_executable(hivt-train main.cc)
target_link_libraries(hivt-train PRIVATE hivt::training hivt::features hivt::map hivt::scene
                                         hivt::common CLI11::CLI11 nlohmann_json::nlohmann_json)
hivt_set_warnings(hivt-train)

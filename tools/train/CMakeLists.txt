# hivt-train: the training loop is hivt::training; scenes are read and preprocessed by
# hivt::inspect's scene source (the server's own library calls). main.cc is flags and files.
add_executable(hivt-train main.cc)
target_link_libraries(hivt-train PRIVATE hivt::training hivt::inspect CLI11::CLI11
                                         nlohmann_json::nlohmann_json)
hivt_set_warnings(hivt-train)

# hivt-synth-traffic: synthetic training scenes (hivt::traffic) written as scene directories that
# hivt-train reads. main.cc is flags and files.
add_executable(hivt-synth-traffic main.cc)
target_link_libraries(hivt-synth-traffic PRIVATE hivt::traffic hivt::map hivt::scene hivt::common
                                                 CLI11::CLI11)
hivt_set_warnings(hivt-synth-traffic)

# request_path_bench: the server's CPU work per Predict outside the model, stage by stage, on
# real scenes (parse, convert, validate, constant-velocity forecast, response, serialize).
add_executable(request_path_bench request_path_bench.cc)
target_link_libraries(request_path_bench PRIVATE hivt::service hivt::serving hivt::client_support
  hivt::scene benchmark::benchmark)
hivt_set_warnings(request_path_bench)

# hd_map_insert_bench: an inline HD map's cost in the map store, held (byte comparison) against
# the SHA-256 it replaced, and new (digest and parse).
add_executable(hd_map_insert_bench hd_map_insert_bench.cc)
target_link_libraries(hd_map_insert_bench PRIVATE hivt::map hivt::common benchmark::benchmark)
hivt_set_warnings(hd_map_insert_bench)

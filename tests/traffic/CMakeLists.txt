# hivt_traffic_test: the road graphs of real HD and OSM maps and the traffic simulator's scenes,
# read back through the scenario reader and the preprocessing the trainer uses.
hivt_add_test(hivt_traffic_test
  SOURCES road_graph_test.cc traffic_simulator_test.cc
  DEPS hivt::traffic hivt::inspect hivt::common)

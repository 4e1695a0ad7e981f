# hivt::traffic: synthetic training scenes on the real HD and OSM lane graphs (hivt-synth-traffic).
# No libtorch: only the map and the scene types.
hivt_add_library(traffic
  SOURCES road_graph.cc traffic_simulator.cc
  PUBLIC_DEPS hivt::map hivt::scene hivt::common)

hivt_add_library(geo
  SOURCES city_frame.cc
  PUBLIC_DEPS hivt::common
  PRIVATE_DEPS PROJ::proj)

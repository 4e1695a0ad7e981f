hivt_add_library(geo
  SOURCES city_frame.cc
  PUBLIC_DEPS hivt::common absl::span absl::status absl::statusor
  PRIVATE_DEPS PROJ::proj absl::strings)

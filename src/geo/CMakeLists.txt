hivt_add_library(geo
  SOURCES city_frame.cc enu_frame.cc mgrs.cc utm_frame.cc
  PUBLIC_DEPS hivt::common absl::span absl::status absl::statusor
  PRIVATE_DEPS PROJ::proj absl::strings absl::str_format)

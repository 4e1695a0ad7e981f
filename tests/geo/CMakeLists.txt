hivt_add_test(hivt_geo_test
  SOURCES city_frame_test.cc enu_frame_test.cc mgrs_test.cc utm_frame_test.cc
  DEPS hivt::geo hivt::common nlohmann_json::nlohmann_json PROJ::proj
  LABEL unit)

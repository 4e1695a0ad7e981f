hivt_add_test(hivt_scene_test
  SOURCES validation_test.cc scenario_csv_test.cc scene_dir_test.cc forecast_metrics_test.cc
          mode_ids_test.cc track_history_test.cc
  DEPS hivt::scene nlohmann_json::nlohmann_json)

# hivt_features_test: preprocessing, batching and decoding (hivt::features) against the fixtures.
hivt_add_test(hivt_features_test
  SOURCES preprocess_test.cc batching_test.cc decode_test.cc features_fixtures.cc
  DEPS hivt::features hivt::model nlohmann_json::nlohmann_json)
# Validation and preprocessing share scene/rules; the agreement test needs both.
target_sources(hivt_features_test PRIVATE rules_test.cc)

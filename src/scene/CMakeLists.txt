# hivt::scene: plain request/answer types, scenario CSV reading, scene directories and validation
# (no tensors; a scene's frame as geo::CityFrameParams), so serving, client and tools can use it
# without libtorch. scene_dir.cc reads the map file naming of the header-only
# map/log_map_archive.h, nothing of hivt::map's library.
hivt_add_library(scene
  SOURCES scene_input.cc scenario_csv.cc scene_dir.cc validation.cc forecast_metrics.cc
          mode_ids.cc track_history.cc
  PUBLIC_DEPS hivt::geo hivt::common)
# The rules validation and preprocessing share (reference agent, forecast selection, bounds).
target_sources(hivt_scene PRIVATE rules.cc)

# hivt::features: scene -> HiVT input tensors (docs/spec/preprocessing.md), batching and decoding.
hivt_add_library(features
  SOURCES preprocess.cc batching.cc decode.cc
  PUBLIC_DEPS hivt::scene hivt::map hivt::model hivt::common)

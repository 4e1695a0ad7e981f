# hivt::scene: plain request/answer types, scenario CSV reading and validation (no tensors), so
# serving, client and tools can use it without libtorch.
hivt_add_library(scene
  SOURCES scene_input.cc scenario_csv.cc validation.cc forecast_metrics.cc
  PUBLIC_DEPS hivt::common
  PRIVATE_DEPS Csv::Csv)
# The rules validation and preprocessing share (reference agent, forecast selection, bounds).
target_sources(hivt_scene PRIVATE rules.cc)

# hivt::features: scene -> HiVT input tensors (preprocessing.md), batching and decoding.
hivt_add_library(features
  SOURCES preprocess.cc batching.cc decode.cc
  PUBLIC_DEPS hivt::scene hivt::map hivt::model hivt::common)

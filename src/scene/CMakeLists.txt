# hivt::scene: plain request/answer types, scenario CSV reading and validation (no tensors), so
# serving, client and tools can use it without libtorch.
hivt_add_library(scene
  SOURCES scene_input.cc scenario_csv.cc validation.cc
  PUBLIC_DEPS hivt::common)

# hivt::features: scene -> HiVT input tensors (preprocessing.md), batching and decoding.
hivt_add_library(features
  SOURCES preprocess.cc
  PUBLIC_DEPS hivt::scene hivt::map hivt::model hivt::common)

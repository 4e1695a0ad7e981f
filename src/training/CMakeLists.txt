# hivt::training: HiVT's loss and the training loop of hivt-train (autograd, AdamW, cosine
# schedule, checkpoints, validation metrics). Beside serving, above model and the features.
hivt_add_library(training
  SOURCES loss.cc trainer.cc
  PUBLIC_DEPS hivt::features hivt::model hivt::scene
  PRIVATE_DEPS nlohmann_json::nlohmann_json)

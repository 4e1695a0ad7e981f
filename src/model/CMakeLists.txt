# hivt::model: HiVT in libtorch (filled in by the model work in progress).
hivt_add_library(model
  SOURCES placeholder.cc
  PUBLIC_DEPS ${TORCH_LIBRARIES} hivt::common)

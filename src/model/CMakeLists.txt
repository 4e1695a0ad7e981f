# hivt::model: HiVT in libtorch (modules file-for-file with the official models/*.py), options,
# strict weight loading, scene-graph batching and parity checks against the reference fixtures.
hivt_add_library(model
  SOURCES
    batched_matmul.cc
    batching.cc
    decoder.cc
    embedding.cc
    global_interactor.cc
    graph_ops.cc
    hivt.cc
    hivt_model.cc
    hivt_options.cc
    local_encoder.cc
    memory.cc
    model_card.cc
    parity.cc
    row_ops.cc
    runtime.cc
    sequential_layers.cc
    step_graph.cc
    tensor_dict.cc
    threads.cc
    weights.cc
  PUBLIC_DEPS ${TORCH_LIBRARIES} hivt::common
  PRIVATE_DEPS nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)

hivt_add_test(hivt_model_test
  SOURCES
    batched_matmul_test.cc
    batching_test.cc
    graph_ops_test.cc
    hivt_model_test.cc
    hivt_options_test.cc
    model_card_test.cc
    parity_test.cc
    row_ops_test.cc
    runtime_test.cc
    weights_test.cc
  DEPS hivt::model)

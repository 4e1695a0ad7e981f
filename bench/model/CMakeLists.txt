# model_bench: HiVT forward per batch size and thread count, against a plain GEMM.
add_executable(model_bench model_bench.cc)
target_link_libraries(model_bench PRIVATE hivt::model benchmark::benchmark)
hivt_set_warnings(model_bench)

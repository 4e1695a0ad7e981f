# preprocess_bench: preprocessing time per real scene (parsed map + SceneInput -> EncodedScene),
# against the HiVT forward of the same scene, plus HD map parsing and decoding for scale.
add_executable(preprocess_bench preprocess_bench.cc)
target_link_libraries(preprocess_bench PRIVATE hivt::features hivt::model hivt::map hivt::scene
  hivt::common
  benchmark::benchmark)
hivt_set_warnings(preprocess_bench)

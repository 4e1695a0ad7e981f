# Google Benchmark binaries, one folder per library they measure; a new one is added to this list.
hivt_add_subdirectories(map model osm preprocess service)

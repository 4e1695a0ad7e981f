// The libFuzzer entry point every target in fuzz/ defines. Built with HIVT_FUZZ (clang,
// -fsanitize=fuzzer) it is driven by libFuzzer; otherwise replay_main.cc runs it once per file,
// which is how ctest replays the seed and regression corpora under the ci preset's sanitizers.
#pragma once

#include <cstddef>
#include <cstdint>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

// An AV2 scenario CSV through the reader that hivt-client and the tools use.
#include "fuzz_target.h"
#include "scene/scenario_csv.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)hivt::scene::ParseScenarioCsv(absl::string_view(reinterpret_cast<const char*>(data), size),
                                      "input.csv");
  return 0;
}

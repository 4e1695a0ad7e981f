// An AV2 scenario CSV through the reader that hivt-client and the tools use.
#include "fuzz_target.h"
#include "scene/scenario_csv.h"
#include "temp_input_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const hivt::fuzz::TempInputFile file(data, size, ".csv");
  (void)hivt::scene::ReadScenarioCsv(file.path());
  return 0;
}

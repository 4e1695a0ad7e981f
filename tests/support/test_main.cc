// The main of every test binary (tests/CMakeLists.txt puts it in place of gtest_main): gtest and
// gmock as gtest_main sets them up, and under CI=true a skipped test fails (support/ci_skips.h).
#include "support/ci_skips.h"

int main(int argc, char** argv) { return hivt::testing::RunAllTestsFailingCiSkips(argc, argv); }

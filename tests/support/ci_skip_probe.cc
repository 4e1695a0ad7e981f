// A test binary for ci_skip_check.cmake, linked with the support main: one test passes, one
// skips for missing data.
#include <gtest/gtest.h>

namespace {

TEST(CiSkipProbe, Passes) { SUCCEED(); }

TEST(CiSkipProbe, SkipsForMissingData) {
  GTEST_SKIP() << "probe data missing: /nonexistent/probe";
  ADD_FAILURE() << "never reached";
}

}  // namespace

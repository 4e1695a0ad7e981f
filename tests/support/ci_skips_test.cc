// The CI skip rule's parts: which environments count as CI, how an allowance matches a test, and
// that every allowance says why. The rule end to end: ci_skip_check.cmake on ci_skip_probe.
#include "support/ci_skips.h"

#include <cstdlib>

#include <gtest/gtest.h>

namespace hivt::testing {
namespace {

// Sets CI for the scope, then restores it.
class ScopedCi {
 public:
  explicit ScopedCi(const char* value) {
    if (const char* old = std::getenv("CI"); old != nullptr) old_ = old;
    had_ = std::getenv("CI") != nullptr;
    if (value == nullptr) {
      unsetenv("CI");
    } else {
      setenv("CI", value, 1);
    }
  }
  ~ScopedCi() {
    if (had_) {
      setenv("CI", old_.c_str(), 1);
    } else {
      unsetenv("CI");
    }
  }

 private:
  bool had_ = false;
  std::string old_;
};

TEST(CiSkipsTest, CiIsTrueOrOneInAnyCase) {
  {
    ScopedCi ci("true");
    EXPECT_TRUE(RunningInCi());
  }
  {
    ScopedCi ci("TRUE");
    EXPECT_TRUE(RunningInCi());
  }
  {
    ScopedCi ci("1");
    EXPECT_TRUE(RunningInCi());
  }
  {
    ScopedCi ci("false");
    EXPECT_FALSE(RunningInCi());
  }
  {
    ScopedCi ci("");
    EXPECT_FALSE(RunningInCi());
  }
  {
    ScopedCi ci(nullptr);
    EXPECT_FALSE(RunningInCi());
  }
}

TEST(CiSkipsTest, AnAllowanceMatchesItsTestOrItsPrefix) {
  const std::vector<CiSkipAllowance> allow_list = {{"GpuTest.Forward", "no GPU in CI"},
                                                   {"TlsTest.*", "no openssl"}};
  ASSERT_NE(FindCiSkipAllowance(allow_list, "GpuTest.Forward"), nullptr);
  EXPECT_EQ(FindCiSkipAllowance(allow_list, "GpuTest.Forward")->reason, "no GPU in CI");
  EXPECT_EQ(FindCiSkipAllowance(allow_list, "GpuTest.ForwardTwice"), nullptr);
  EXPECT_EQ(FindCiSkipAllowance(allow_list, "GpuTest.Backward"), nullptr);
  EXPECT_NE(FindCiSkipAllowance(allow_list, "TlsTest.MutualTls"), nullptr);
  EXPECT_EQ(FindCiSkipAllowance(allow_list, "TlsTes.MutualTls"), nullptr);
  EXPECT_EQ(FindCiSkipAllowance({}, "ParityFixturesTest.FixtureDirectoryIsPresent"), nullptr);
}

TEST(CiSkipsTest, TheAllowListIsTinyAndSaysWhy) {
  EXPECT_LE(CiSkipAllowList().size(), 3u);
  for (const CiSkipAllowance& allowance : CiSkipAllowList()) {
    EXPECT_FALSE(allowance.test.empty());
    EXPECT_GT(allowance.reason.size(), 10u) << allowance.test;
  }
}

}  // namespace
}  // namespace hivt::testing

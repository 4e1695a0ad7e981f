// The CI skip rule's parts: which environments count as CI, how an allowance matches a test, and
// that every allowance says why. The rule end to end: ci_skip_check.cmake on ci_skip_probe.
#include "support/ci_skips.h"

#include <gtest/gtest.h>

#include "support/scoped_env.h"

namespace hivt::testing {
namespace {

TEST(CiSkipsTest, CiIsTrueOrOneInAnyCase) {
  {
    ScopedEnv ci("CI", "true");
    EXPECT_TRUE(RunningInCi());
  }
  {
    ScopedEnv ci("CI", "TRUE");
    EXPECT_TRUE(RunningInCi());
  }
  {
    ScopedEnv ci("CI", "1");
    EXPECT_TRUE(RunningInCi());
  }
  {
    ScopedEnv ci("CI", "false");
    EXPECT_FALSE(RunningInCi());
  }
  {
    ScopedEnv ci("CI", "");
    EXPECT_FALSE(RunningInCi());
  }
  {
    ScopedEnv ci("CI", nullptr);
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

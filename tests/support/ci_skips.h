// Skipped tests under CI. CI runs with CI=true and the shared data present, so a test that skips
// there (for missing data, say) would leave a green run that checked nothing: with CI=true the
// support main (test_main.cc) fails the binary for every skip, naming the test and its reason,
// except for the few tests of CiSkipAllowList(), each with why it may skip there.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <gtest/gtest.h>

namespace hivt::testing {

struct CiSkipAllowance {
  std::string test;    // "Suite.Name"; a trailing '*' matches any rest ("Suite.*")
  std::string reason;  // why it may skip under CI
};

// The tests that may skip under CI=true.
const std::vector<CiSkipAllowance>& CiSkipAllowList();

// True when the environment says CI ("CI" is "true" or "1", any case).
bool RunningInCi();

// The allowance that covers `test` ("Suite.Name"), or null.
const CiSkipAllowance* FindCiSkipAllowance(const std::vector<CiSkipAllowance>& allow_list,
                                           std::string_view test);

// Why `info` was skipped: the messages of its GTEST_SKIP, or a note when the skip came from the
// suite's set-up.
std::string SkipReason(const ::testing::TestInfo& info);

struct SkippedTest {
  std::string test;
  std::string reason;
  const CiSkipAllowance* allowance = nullptr;  // null: not allowed to skip under CI
};

// Takes the place of gtest's default result printer. It records every skipped test, appends
// it to the file named by $HIVT_TEST_SKIP_LOG (one "binary<TAB>test<TAB>reason" line, for
// scripts/test.sh's summary), and with `fail_skips` prints a skip that no allowance covers as a
// failure. Output that names no such skip is the default printer's.
class CiSkipPrinter : public ::testing::TestEventListener {
 public:
  CiSkipPrinter(std::unique_ptr<::testing::TestEventListener> default_printer, bool fail_skips,
                std::vector<CiSkipAllowance> allow_list, std::string binary);

  // The skips no allowance covers, under `fail_skips`; each one fails the binary.
  const std::vector<SkippedTest>& failed_skips() const { return failed_skips_; }

  void OnTestProgramStart(const ::testing::UnitTest& unit_test) override;
  void OnTestIterationStart(const ::testing::UnitTest& unit_test, int iteration) override;
  void OnEnvironmentsSetUpStart(const ::testing::UnitTest& unit_test) override;
  void OnEnvironmentsSetUpEnd(const ::testing::UnitTest& unit_test) override;
  void OnTestSuiteStart(const ::testing::TestSuite& test_suite) override;
  void OnTestStart(const ::testing::TestInfo& test_info) override;
  void OnTestPartResult(const ::testing::TestPartResult& result) override;
  void OnTestEnd(const ::testing::TestInfo& test_info) override;
  void OnTestSuiteEnd(const ::testing::TestSuite& test_suite) override;
  void OnEnvironmentsTearDownStart(const ::testing::UnitTest& unit_test) override;
  void OnEnvironmentsTearDownEnd(const ::testing::UnitTest& unit_test) override;
  void OnTestIterationEnd(const ::testing::UnitTest& unit_test, int iteration) override;
  void OnTestProgramEnd(const ::testing::UnitTest& unit_test) override;

 private:
  std::unique_ptr<::testing::TestEventListener> default_printer_;
  const bool fail_skips_;
  const std::vector<CiSkipAllowance> allow_list_;
  const std::string binary_;
  std::vector<SkippedTest> skips_;
  std::vector<SkippedTest> failed_skips_;
};

// Runs every test as gtest_main would, with a CiSkipPrinter under RunningInCi(); the exit code
// of the binary.
int RunAllTestsFailingCiSkips(int argc, char** argv);

}  // namespace hivt::testing

#include "support/ci_skips.h"

#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <utility>

#include <gmock/gmock.h>

namespace hivt::testing {
namespace {

std::string FullName(const ::testing::TestInfo& info) {
  return std::string(info.test_suite_name()) + "." + info.name();
}

std::string OneLine(std::string text) {
  for (char& c : text) {
    if (c == '\n' || c == '\r' || c == '\t') c = ' ';
  }
  while (!text.empty() && text.back() == ' ') text.pop_back();
  return text;
}

const char* Plural(int count) { return count == 1 ? "" : "s"; }

}  // namespace

const std::vector<CiSkipAllowance>& CiSkipAllowList() {
  // Every test that skips does so for data or tools CI provides (the shared data, openssl from
  // scripts/debian-packages.txt), so none may skip there. Add an entry only with the reason.
  static const std::vector<CiSkipAllowance> allow_list;
  return allow_list;
}

bool RunningInCi() {
  const char* ci = std::getenv("CI");
  if (ci == nullptr) return false;
  std::string value(ci);
  for (char& c : value) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return value == "true" || value == "1";
}

const CiSkipAllowance* FindCiSkipAllowance(const std::vector<CiSkipAllowance>& allow_list,
                                           std::string_view test) {
  for (const CiSkipAllowance& allowance : allow_list) {
    const std::string_view pattern = allowance.test;
    if (!pattern.empty() && pattern.back() == '*') {
      if (test.substr(0, pattern.size() - 1) == pattern.substr(0, pattern.size() - 1)) {
        return &allowance;
      }
    } else if (test == pattern) {
      return &allowance;
    }
  }
  return nullptr;
}

std::string SkipReason(const ::testing::TestInfo& info) {
  std::string reason;
  const ::testing::TestResult& result = *info.result();
  for (int i = 0; i < result.total_part_count(); ++i) {
    const ::testing::TestPartResult& part = result.GetTestPartResult(i);
    if (!part.skipped()) continue;
    if (!reason.empty()) reason += "; ";
    reason += part.message();
  }
  if (reason.empty()) reason = "skipped by its test suite's set-up";
  return OneLine(std::move(reason));
}

CiSkipPrinter::CiSkipPrinter(std::unique_ptr<::testing::TestEventListener> default_printer,
                             bool fail_skips, std::vector<CiSkipAllowance> allow_list,
                             std::string binary)
    : default_printer_(std::move(default_printer)),
      fail_skips_(fail_skips),
      allow_list_(std::move(allow_list)),
      binary_(std::move(binary)) {}

void CiSkipPrinter::OnTestProgramStart(const ::testing::UnitTest& unit_test) {
  default_printer_->OnTestProgramStart(unit_test);
}
void CiSkipPrinter::OnTestIterationStart(const ::testing::UnitTest& unit_test, int iteration) {
  skips_.clear();
  failed_skips_.clear();
  default_printer_->OnTestIterationStart(unit_test, iteration);
}
void CiSkipPrinter::OnEnvironmentsSetUpStart(const ::testing::UnitTest& unit_test) {
  default_printer_->OnEnvironmentsSetUpStart(unit_test);
}
void CiSkipPrinter::OnEnvironmentsSetUpEnd(const ::testing::UnitTest& unit_test) {
  default_printer_->OnEnvironmentsSetUpEnd(unit_test);
}
void CiSkipPrinter::OnTestSuiteStart(const ::testing::TestSuite& test_suite) {
  default_printer_->OnTestSuiteStart(test_suite);
}
void CiSkipPrinter::OnTestStart(const ::testing::TestInfo& test_info) {
  default_printer_->OnTestStart(test_info);
}
void CiSkipPrinter::OnTestPartResult(const ::testing::TestPartResult& result) {
  default_printer_->OnTestPartResult(result);
}

void CiSkipPrinter::OnTestEnd(const ::testing::TestInfo& test_info) {
  if (!test_info.result()->Skipped()) {
    default_printer_->OnTestEnd(test_info);
    return;
  }
  SkippedTest skip{FullName(test_info), SkipReason(test_info),
                   FindCiSkipAllowance(allow_list_, FullName(test_info))};
  if (const char* log = std::getenv("HIVT_TEST_SKIP_LOG"); log != nullptr && *log != '\0') {
    std::ofstream(log, std::ios::app)
        << binary_ << '\t' << skip.test << '\t' << skip.reason << '\n';
  }
  skips_.push_back(skip);
  if (!fail_skips_ || skip.allowance != nullptr) {
    default_printer_->OnTestEnd(test_info);
    return;
  }
  // Not gtest's "[  SKIPPED ]" line: ctest would count the test as skipped, not failed.
  std::printf("[  FAILED  ] %s: skipped under CI=true, where every test must run: %s\n",
              skip.test.c_str(), skip.reason.c_str());
  std::fflush(stdout);
  failed_skips_.push_back(std::move(skip));
}

void CiSkipPrinter::OnTestSuiteEnd(const ::testing::TestSuite& test_suite) {
  default_printer_->OnTestSuiteEnd(test_suite);
}
void CiSkipPrinter::OnEnvironmentsTearDownStart(const ::testing::UnitTest& unit_test) {
  default_printer_->OnEnvironmentsTearDownStart(unit_test);
}
void CiSkipPrinter::OnEnvironmentsTearDownEnd(const ::testing::UnitTest& unit_test) {
  default_printer_->OnEnvironmentsTearDownEnd(unit_test);
}

void CiSkipPrinter::OnTestIterationEnd(const ::testing::UnitTest& unit_test, int iteration) {
  if (failed_skips_.empty()) {
    default_printer_->OnTestIterationEnd(unit_test, iteration);
    return;
  }
  // gtest's summary would list the skips as "[  SKIPPED ]"; this one lists them as failures.
  std::printf("[==========] %d test%s from %d test suite%s ran. (%lld ms total)\n",
              unit_test.test_to_run_count(), Plural(unit_test.test_to_run_count()),
              unit_test.test_suite_to_run_count(), Plural(unit_test.test_suite_to_run_count()),
              static_cast<long long>(unit_test.elapsed_time()));
  std::printf("[  PASSED  ] %d test%s.\n", unit_test.successful_test_count(),
              Plural(unit_test.successful_test_count()));
  for (const SkippedTest& skip : skips_) {
    if (skip.allowance != nullptr) {
      std::printf("[ SKIP OK  ] %s: %s (may skip under CI: %s)\n", skip.test.c_str(),
                  skip.reason.c_str(), skip.allowance->reason.c_str());
    }
  }
  const int failed = unit_test.failed_test_count();
  if (failed > 0) {
    std::printf("[  FAILED  ] %d test%s, listed below:\n", failed, Plural(failed));
    for (int i = 0; i < unit_test.total_test_suite_count(); ++i) {
      const ::testing::TestSuite& suite = *unit_test.GetTestSuite(i);
      for (int j = 0; j < suite.total_test_count(); ++j) {
        const ::testing::TestInfo& info = *suite.GetTestInfo(j);
        if (info.should_run() && info.result()->Failed()) {
          std::printf("[  FAILED  ] %s\n", FullName(info).c_str());
        }
      }
    }
  }
  const int count = static_cast<int>(failed_skips_.size());
  std::printf("[  FAILED  ] %d test%s skipped under CI=true, listed below:\n", count,
              Plural(count));
  for (const SkippedTest& skip : failed_skips_) {
    std::printf("[  FAILED  ] %s: %s\n", skip.test.c_str(), skip.reason.c_str());
  }
  std::printf(
      "\nCI=true: a skipped test fails, so that a green run has run every check. Provide what the "
      "test needs (HIVT_SHARED_DIR), or list it with a reason in tests/support/ci_skips.cc.\n");
  std::fflush(stdout);
}

void CiSkipPrinter::OnTestProgramEnd(const ::testing::UnitTest& unit_test) {
  default_printer_->OnTestProgramEnd(unit_test);
}

int RunAllTestsFailingCiSkips(int argc, char** argv) {
  ::testing::InitGoogleMock(&argc, argv);
  ::testing::TestEventListeners& listeners = ::testing::UnitTest::GetInstance()->listeners();
  CiSkipPrinter* printer = nullptr;
  if (::testing::TestEventListener* default_printer = listeners.default_result_printer();
      default_printer != nullptr) {
    listeners.Release(default_printer);
    auto owned = std::make_unique<CiSkipPrinter>(
        std::unique_ptr<::testing::TestEventListener>(default_printer), RunningInCi(),
        CiSkipAllowList(), argc > 0 ? std::filesystem::path(argv[0]).filename().string() : "");
    printer = owned.get();
    listeners.Append(owned.release());  // gtest owns it from here
  }
  const int status = RUN_ALL_TESTS();
  if (status != 0) return status;
  return printer != nullptr && !printer->failed_skips().empty() ? 1 : 0;
}

}  // namespace hivt::testing

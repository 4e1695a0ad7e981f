// The hivt-client binary's usage checks, which run before it connects to anything.
#include <filesystem>
#include <string>

#include <absl/strings/str_cat.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/paths.h"
#include "support/binary_test.h"

namespace hivt {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// hivt-client against a port nothing listens on: every case fails before it connects.
class ClientCliTest : public testing::BinaryTest {
 protected:
  ClientCliTest() : BinaryTest(HIVT_CLIENT_BINARY, "hivt_client_cli") {}
};

TEST_F(ClientCliTest, AnEvalLabelThatWouldBreakTheCsvIsAUsageError) {
  for (const char* label : {"HiVT, HD", "say \\\"hd\\\""}) {
    EXPECT_EQ(Run(absl::StrCat("eval --target 127.0.0.1:1 --scenes '",
                               (SourceDir() / "data/scenes").string(), "' --csv '",
                               (dir_ / "eval.csv").string(), "' --label \"", label, "\"")),
              2)
        << label;
    EXPECT_THAT(Stderr(), HasSubstr("a label may not contain commas, quotes or line breaks"));
    EXPECT_FALSE(fs::exists(dir_ / "eval.csv"));
  }
}

}  // namespace
}  // namespace hivt

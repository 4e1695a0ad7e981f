// The hivt-client binary's usage checks, which run before it connects to anything.
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <absl/strings/str_cat.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include "common/paths.h"

namespace hivt {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

class ClientCliTest : public ::testing::Test {
 protected:
  void SetUp() override { fs::create_directories(dir_); }
  void TearDown() override { fs::remove_all(dir_); }

  // Runs hivt-client with `args` against a port nothing listens on; returns the exit code.
  int Run(const std::string& args) {
    const std::string command =
        absl::StrCat("'", HIVT_CLIENT_BINARY, "' ", args, " 2>'", (dir_ / "stderr").string(), "'");
    const int status = std::system(command.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::string Stderr() const {
    std::ifstream in(dir_ / "stderr");
    return std::string(std::istreambuf_iterator<char>(in), {});
  }

  const fs::path dir_ = fs::temp_directory_path() / ("hivt_client_cli_" + std::to_string(getpid()));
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

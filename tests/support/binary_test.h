// A fixture for a command-line binary under test: runs it through the shell with its stdout and
// stderr kept in a scratch directory that lives as long as the test.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <utility>

#include <absl/strings/str_cat.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

namespace hivt::testing {

class BinaryTest : public ::testing::Test {
 protected:
  // `binary`: the path to run; `name`: the scratch directory's prefix under the temp directory.
  BinaryTest(std::string binary, const std::string& name)
      : dir_(std::filesystem::temp_directory_path() / (name + "_" + std::to_string(getpid()))),
        binary_(std::move(binary)) {}

  void SetUp() override { std::filesystem::create_directories(dir_); }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // Runs the binary with `args` (shell words); returns its exit code, -1 when it did not exit.
  int Run(const std::string& args) {
    const std::string command =
        absl::StrCat("'", binary_, "' ", args, " >'", (dir_ / "stdout").string(), "' 2>'",
                     (dir_ / "stderr").string(), "'");
    const int status = std::system(command.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

  // What the last run wrote to stdout and stderr.
  std::string Stdout() const { return ReadFile(dir_ / "stdout"); }
  std::string Stderr() const { return ReadFile(dir_ / "stderr"); }

  static std::string ReadFile(const std::filesystem::path& path) {
    std::ifstream in(path);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }

  const std::filesystem::path dir_;

 private:
  const std::string binary_;
};

}  // namespace hivt::testing

#include "inspect/inspect_test_support.h"

#include <algorithm>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "support/fixture_paths.h"

namespace hivt::inspect::testing {

std::vector<std::string> PreprocessFixtureScenes() {
  return ::hivt::testing::FixtureDirectories("fixtures/preprocess", "meta.json");
}

std::vector<std::string> OsmFixtureScenes() {
  return ::hivt::testing::FixtureDirectories("fixtures/osm", "meta.json");
}

std::filesystem::path FreshTempDir() {
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = std::string(info->test_suite_name()) + "." + info->name();
  std::replace(name.begin(), name.end(), '/', '_');
  const std::filesystem::path root =
      std::filesystem::path(::testing::TempDir()) / "hivt_inspect_test" / name;
  // The test's directory is emptied on its first call; later calls get new subdirectories.
  static std::string current_test;
  static int calls = 0;
  if (current_test != name) {
    current_test = name;
    calls = 0;
    std::filesystem::remove_all(root);
  }
  const std::filesystem::path dir = root / std::to_string(calls++);
  std::filesystem::create_directories(dir);
  return dir;
}

nlohmann::json ReadJsonFile(const std::filesystem::path& file) {
  std::ifstream in(file);
  EXPECT_TRUE(in.is_open()) << "cannot read " << file;
  if (!in) return nlohmann::json::object();
  return nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
}

std::string ReadFile(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

void WriteFile(const std::filesystem::path& file, const std::string& bytes) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out << bytes;
  EXPECT_TRUE(out.good()) << "cannot write " << file;
}

}  // namespace hivt::inspect::testing

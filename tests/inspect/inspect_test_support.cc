#include "inspect/inspect_test_support.h"

#include <algorithm>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

namespace hivt::inspect::testing {

const std::vector<std::string>& PreprocessFixtureScenes() {
  static const std::vector<std::string> kScenes = {
      "0a1e6f0a-1817-4a98-b02e-db8c9327d151",       "0a1e6f0a-1817-4a98-b02e-db8c9327d151_r125",
      "0a1e6f0a-1817-4a98-b02e-db8c9327d151_nomap", "edge_cases",
      "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s000",  "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s010",
      "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s020",  "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s030",
      "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s040",  "3bffdcff-c3a7-38b6-a0f2-64196d130958_s000",
      "3bffdcff-c3a7-38b6-a0f2-64196d130958_s010",  "3bffdcff-c3a7-38b6-a0f2-64196d130958_s020",
      "7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s000",  "7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s010",
      "7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s020",  "7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s030",
      "7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s040",
  };
  return kScenes;
}

const std::vector<std::string>& OsmFixtureScenes() {
  static const std::vector<std::string> kScenes = {
      "0a1e6f0a-1817-4a98-b02e-db8c9327d151",      "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s000",
      "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s010", "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s020",
      "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s030", "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s040",
      "3bffdcff-c3a7-38b6-a0f2-64196d130958_s000", "3bffdcff-c3a7-38b6-a0f2-64196d130958_s010",
      "3bffdcff-c3a7-38b6-a0f2-64196d130958_s020", "7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s000",
      "7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s010", "7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s020",
      "7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s030", "7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s040",
  };
  return kScenes;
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

std::vector<std::string> SubdirectoriesWith(const std::filesystem::path& dir,
                                            const std::string& marker) {
  std::vector<std::string> names;
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator(dir, error)) {
    if (entry.is_directory() && std::filesystem::exists(entry.path() / marker)) {
      names.push_back(entry.path().filename().string());
    }
  }
  std::sort(names.begin(), names.end());
  return names;
}

}  // namespace hivt::inspect::testing

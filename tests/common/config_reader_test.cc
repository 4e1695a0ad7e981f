#include "common/config_reader.h"

#include <fstream>

#include <gtest/gtest.h>

namespace hivt {
namespace {

TEST(ConfigReaderTest, ReadsTypedValuesAndKeepsDefaultsForAbsentKeys) {
  absl::StatusOr<ConfigNode> root =
      ConfigNode::ParseString("server:\n  port: 42\n  name: alpha\n", "test.yaml");
  ASSERT_TRUE(root.ok()) << root.status();
  absl::StatusOr<std::optional<ConfigNode>> server = root->Child("server");
  ASSERT_TRUE(server.ok() && server->has_value());
  int port = 7;
  std::string name;
  double ratio = 0.5;
  EXPECT_TRUE((*server)->Read("port", &port).ok());
  EXPECT_TRUE((*server)->Read("name", &name).ok());
  EXPECT_TRUE((*server)->Read("ratio", &ratio).ok());
  EXPECT_EQ(port, 42);
  EXPECT_EQ(name, "alpha");
  EXPECT_EQ(ratio, 0.5) << "an absent key must keep the default";
}

TEST(ConfigReaderTest, NamesTheKeyPathOfAValueOfTheWrongType) {
  absl::StatusOr<ConfigNode> root = ConfigNode::ParseString("server:\n  port: many\n", "t.yaml");
  ASSERT_TRUE(root.ok());
  absl::StatusOr<std::optional<ConfigNode>> server = root->Child("server");
  ASSERT_TRUE(server.ok() && server->has_value());
  int port = 0;
  absl::Status status = (*server)->Read("port", &port);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("server.port: expected an integer"), std::string::npos) << status;
}

TEST(ConfigReaderTest, RejectsUnknownKeysByPath) {
  absl::StatusOr<ConfigNode> root = ConfigNode::ParseString("server:\n  prot: 1\n", "t.yaml");
  ASSERT_TRUE(root.ok());
  absl::StatusOr<std::optional<ConfigNode>> server = root->Child("server");
  ASSERT_TRUE(server.ok() && server->has_value());
  absl::Status status = (*server)->CheckKeys({"port"});
  EXPECT_NE(status.message().find("server.prot: unknown key"), std::string::npos) << status;
}

TEST(ConfigReaderTest, ReportsMalformedYamlWithTheSourceName) {
  absl::StatusOr<ConfigNode> root = ConfigNode::ParseString("server: [unclosed\n", "bad.yaml");
  ASSERT_FALSE(root.ok());
  EXPECT_NE(root.status().message().find("bad.yaml"), std::string::npos) << root.status();
}

TEST(ConfigReaderTest, ResolvesRelativePathsAgainstTheConfigFile) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "hivt_config_test";
  std::filesystem::create_directories(dir);
  const std::filesystem::path file = dir / "server.yaml";
  {
    std::ofstream out(file);
    out << "weights: models/w.pt\n";
  }
  absl::StatusOr<ConfigNode> root = ConfigNode::ParseFile(file);
  ASSERT_TRUE(root.ok()) << root.status();
  std::string weights;
  ASSERT_TRUE(root->ReadPath("weights", &weights).ok());
  EXPECT_EQ(weights, (dir / "models/w.pt").string());
}

TEST(ConfigReaderTest, MissingFileIsNotFound) {
  absl::StatusOr<ConfigNode> root = ConfigNode::ParseFile("/nonexistent/hivt.yaml");
  EXPECT_EQ(root.status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace hivt

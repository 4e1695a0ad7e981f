// Model cards: a model directory describes its model (docs/model-card.md).
#include "model/model_card.h"

#include <fstream>
#include <sstream>

#include <absl/strings/match.h>
#include <gtest/gtest.h>

#include "common/paths.h"

namespace hivt::model {
namespace {

std::string ReadText(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

const std::filesystem::path kBundledHd = SourceDir() / "models/hivt64-hd";

TEST(ModelCardTest, TheBundledDirectoriesDescribeTheirModels) {
  for (const auto& [dir, source, radius] : {std::tuple{"hivt64-hd", "hd", 100.0},
                                            {"hivt64-osm", "osm", 125.0},
                                            {"hivt64-nomap", "none", 100.0}}) {
    absl::StatusOr<ModelDirectory> opened = OpenModelDirectory(SourceDir() / "models" / dir);
    ASSERT_TRUE(opened.ok()) << opened.status();
    EXPECT_EQ(opened->card.name, dir);
    EXPECT_TRUE(opened->card.trained);
    EXPECT_EQ(opened->card.map_source, source);
    EXPECT_EQ(opened->card.model.embed_dim, 64);
    EXPECT_TRUE(opened->card.model.class_input);
    EXPECT_EQ(opened->card.model.map_radius, radius);
    EXPECT_EQ(opened->card.model.historical_steps, 50);
    EXPECT_EQ(opened->weights, SourceDir() / "models" / dir / "weights.pt");
    EXPECT_EQ(opened->weights_sha256, opened->card.weights_sha256) << "the card names its weights";
  }
}

TEST(ModelCardTest, MergeKeepsTheOtherSectionsAndRoundTrips) {
  const std::string text = ReadText(kBundledHd / kModelCardFile);
  absl::StatusOr<ModelCard> card = ParseModelCard(text, "card.json");
  ASSERT_TRUE(card.ok()) << card.status();
  card->name = "renamed";
  card->model.map_radius = 75.0;
  absl::StatusOr<std::string> merged = MergeModelCard(*card, text);
  ASSERT_TRUE(merged.ok()) << merged.status();
  EXPECT_TRUE(absl::StrContains(*merged, "\"last_validation\"")) << "the trainer's sections stay";
  absl::StatusOr<ModelCard> again = ParseModelCard(*merged, "merged");
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->name, "renamed");
  EXPECT_EQ(again->model.map_radius, 75.0);
  EXPECT_EQ(again->weights_sha256, card->weights_sha256);
  EXPECT_EQ(again->model.embed_dim, card->model.embed_dim);
}

TEST(ModelCardTest, NamesTheFieldOfABadCard) {
  const std::string good = ReadText(kBundledHd / kModelCardFile);
  const auto error_of = [&](const std::string& from, const std::string& to) {
    std::string text = good;
    const size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    text.replace(at, from.size(), to);
    return std::string(ParseModelCard(text, "x/card.json").status().message());
  };
  const struct {
    const char* from;
    const char* to;
    const char* error;
  } kCases[] = {
      {"\"schema\": 1", "\"schema\": 2",
       "x/card.json: schema: version 2 is not 1 (docs/model-card.md)"},
      {"\"embed_dim\": 64", "\"embed_dims\": 64",
       "x/card.json: model.embed_dims: unknown hyper-parameter"},
      {"\"trained\": true", "\"trained\": \"yes\"", "x/card.json: trained: wrong type"},
      {"\"architecture\": \"hivt\"", "\"architecture\": \"qcnet\"",
       "x/card.json: architecture: 'qcnet' is not served (only hivt)"},
      {"\"map_source\": \"hd\"", "\"map_source\": \"lidar\"",
       "x/card.json: map_source: 'lidar': expected hd, osm or none"},
      {"\"name\": \"hivt64-hd\"", "\"name\": \"\"", "x/card.json: name: must be 1 to 64 bytes"},
  };
  for (const auto& c : kCases) EXPECT_EQ(error_of(c.from, c.to), c.error) << c.to;
  EXPECT_EQ(ParseModelCard("[1, 2]", "x/card.json").status().message(),
            "x/card.json: not a JSON object");
}

TEST(ModelCardTest, ADirectoryWhoseWeightsDoNotMatchItsCardIsRefused) {
  const std::filesystem::path dir =
      std::filesystem::path(::testing::TempDir()) / "model_card_test_replaced";
  std::filesystem::create_directories(dir);
  std::filesystem::copy_file(kBundledHd / kModelCardFile, dir / kModelCardFile,
                             std::filesystem::copy_options::overwrite_existing);
  std::ofstream(dir / kModelWeightsFile) << "other weights";
  const absl::Status status = OpenModelDirectory(dir).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_TRUE(absl::StrContains(status.message(), "differs from the card's")) << status;
  EXPECT_EQ(OpenModelDirectory(dir / "missing").status().code(), absl::StatusCode::kNotFound);
}

TEST(ModelCardTest, TheFixtureCardsDescribeTheSharedWeights) {
  const std::filesystem::path cards = SourceDir() / "tests/fixtures/cards";
  for (const char* name : {"a_hivt64_av1_single", "c_hivt128_av2_single"}) {
    absl::StatusOr<ModelCard> card =
        ParseModelCard(ReadText(cards / (std::string(name) + ".json")), name);
    ASSERT_TRUE(card.ok()) << card.status();
    EXPECT_FALSE(card->trained) << "fixture weights are untrained";
    EXPECT_EQ(card->weights_sha256.size(), 64u);
  }
}

}  // namespace
}  // namespace hivt::model

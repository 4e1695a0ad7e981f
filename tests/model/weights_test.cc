// Strict state_dict loading: names and shapes as the official model, every offender reported.
#include "model/weights.h"

#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include <ATen/ATen.h>
#include <absl/strings/str_split.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include "model/fixture_cases.h"
#include "model/hivt.h"
#include "model/hivt_model.h"

namespace hivt::model {
namespace {

using testing::FixtureRoot;
using ::testing::HasSubstr;

HivtOptions Hivt64Options() {
  HivtOptions options;
  options.historical_steps = 20;
  options.future_steps = 30;
  options.embed_dim = 64;
  return options;
}

// name -> "[a, b]" from state_dict_keys_hivt*.txt (key, shape, dtype, kind; # comments).
std::map<std::string, std::string> ReadKeyFile(const std::filesystem::path& path) {
  std::map<std::string, std::string> keys;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    const std::vector<std::string> fields = absl::StrSplit(line, '\t');
    if (fields.size() >= 2) keys[fields[0]] = fields[1];
  }
  return keys;
}

std::string Shape(const at::Tensor& tensor) {
  std::ostringstream out;
  out << "[";
  for (int64_t d = 0; d < tensor.dim(); ++d) out << (d > 0 ? ", " : "") << tensor.size(d);
  out << "]";
  return out.str();
}

TEST(WeightsTest, ModelNamesAndShapesAreTheOfficialStateDict) {
  struct Case {
    std::string key_file;
    HivtOptions options;
  };
  HivtOptions hivt128;
  hivt128.embed_dim = 128;
  for (const Case& c : {Case{"state_dict_keys_hivt64.txt", Hivt64Options()},
                        Case{"state_dict_keys_hivt128.txt", hivt128}}) {
    const std::filesystem::path path = FixtureRoot() / c.key_file;
    if (!std::filesystem::exists(path)) GTEST_SKIP() << "missing " << path;
    const std::map<std::string, std::string> official = ReadKeyFile(path);
    absl::StatusOr<TensorDict> ours = InitialStateDict(c.options, /*seed=*/1);
    ASSERT_TRUE(ours.ok()) << ours.status();
    std::map<std::string, std::string> our_keys;
    for (const auto& [name, tensor] : *ours) our_keys[name] = Shape(tensor);
    EXPECT_EQ(our_keys, official) << c.key_file;
  }
}

TEST(WeightsTest, InitialStateDictLoadsBackWithoutProblems) {
  absl::StatusOr<TensorDict> dict = InitialStateDict(Hivt64Options(), /*seed=*/7);
  ASSERT_TRUE(dict.ok()) << dict.status();
  HiVT model(Hivt64Options());
  EXPECT_TRUE(ApplyStateDict(*dict, *model).ok());
  EXPECT_TRUE(model->named_parameters()["decoder.pi.6.weight"].equal(
      *FindTensor(*dict, "decoder.pi.6.weight")));
}

TEST(WeightsTest, ReportsEveryMissingUnexpectedAndMisshapedEntryAndCopiesNothing) {
  absl::StatusOr<TensorDict> dict = InitialStateDict(Hivt64Options(), /*seed=*/7);
  ASSERT_TRUE(dict.ok()) << dict.status();
  TensorDict broken;
  for (const auto& [name, tensor] : *dict) {
    if (name == "decoder.pi.6.bias" || name == "global_interactor.norm.weight") continue;
    if (name == "local_encoder.aa_encoder.lin_q.weight") {
      broken.emplace_back(name, at::zeros({64, 32}));
    } else {
      broken.emplace_back(name, tensor.clone().fill_(0.5));
    }
  }
  broken.emplace_back("local_encoder.aa_encoder.lin_x.weight", at::zeros({64, 64}));
  HiVT model(Hivt64Options());
  const at::Tensor before = model->named_parameters()["decoder.pi.0.weight"].clone();
  const absl::Status status = ApplyStateDict(broken, *model);
  ASSERT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
  EXPECT_THAT(status.message(), HasSubstr("4 problem(s)"));
  EXPECT_THAT(status.message(), HasSubstr("decoder.pi.6.bias: missing"));
  EXPECT_THAT(status.message(), HasSubstr("global_interactor.norm.weight: missing"));
  EXPECT_THAT(status.message(), HasSubstr("local_encoder.aa_encoder.lin_x.weight: unexpected"));
  EXPECT_THAT(status.message(),
              HasSubstr("local_encoder.aa_encoder.lin_q.weight: shape [64, 32] in the file, "
                        "[64, 64] in the model"));
  EXPECT_TRUE(model->named_parameters()["decoder.pi.0.weight"].equal(before))
      << "a failed load must not copy anything";
}

TEST(WeightsTest, RejectsDuplicatedAndNonFloatingEntries) {
  absl::StatusOr<TensorDict> dict = InitialStateDict(Hivt64Options(), /*seed=*/7);
  ASSERT_TRUE(dict.ok()) << dict.status();
  dict->emplace_back("decoder.pi.6.bias", at::zeros({1}));
  for (auto& [name, tensor] : *dict) {
    if (name == "decoder.loc.3.bias") tensor = at::zeros({60}, at::kLong);
  }
  HiVT model(Hivt64Options());
  const absl::Status status = ApplyStateDict(*dict, *model);
  EXPECT_THAT(status.message(), HasSubstr("decoder.pi.6.bias: duplicated"));
  EXPECT_THAT(status.message(), HasSubstr("decoder.loc.3.bias: not a floating-point tensor"));
}

TEST(WeightsTest, MissingWeightsFileIsNotFoundNamingThePath) {
  const absl::StatusOr<std::unique_ptr<HivtModel>> model =
      HivtModel::Create(Hivt64Options(), "/nonexistent/weights.pt");
  EXPECT_EQ(model.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(model.status().message(), HasSubstr("/nonexistent/weights.pt"));
}

TEST(WeightsTest, OfficialWeightsWithClassInputReportTheMissingTypeTable) {
  const std::filesystem::path weights = FixtureRoot() / "a_hivt64_av1_single" / "weights.pt";
  if (!std::filesystem::exists(weights)) GTEST_SKIP() << "missing " << weights;
  HivtOptions options = Hivt64Options();
  options.class_input = true;
  const absl::StatusOr<std::unique_ptr<HivtModel>> model = HivtModel::Create(options, weights);
  ASSERT_EQ(model.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(
      model.status().message(),
      HasSubstr("local_encoder.aa_encoder.type_embed.weight: missing (model shape [10, 64])"));
  EXPECT_THAT(model.status().message(), HasSubstr(weights.string()));
}

TEST(WeightsTest, WrongArchitectureForTheFileNamesMisshapedEntries) {
  const std::filesystem::path weights = FixtureRoot() / "a_hivt64_av1_single" / "weights.pt";
  if (!std::filesystem::exists(weights)) GTEST_SKIP() << "missing " << weights;
  HivtOptions options = Hivt64Options();
  options.historical_steps = 50;  // the file is a 20-step model
  const absl::StatusOr<std::unique_ptr<HivtModel>> model = HivtModel::Create(options, weights);
  ASSERT_EQ(model.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(model.status().message(),
              HasSubstr("local_encoder.aa_encoder.bos_token: shape [20, 64] in the file, [50, 64] "
                        "in the model"));
}

TEST(WeightsTest, SavedStateDictsLoadBackInOrderWithTheSameValues) {
  const absl::StatusOr<TensorDict> initial = InitialStateDict(Hivt64Options(), 9);
  ASSERT_TRUE(initial.ok());
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("hivt_saved_" + std::to_string(getpid()) + ".pt");
  ASSERT_TRUE(SaveTensorDict(*initial, path).ok());
  EXPECT_FALSE(std::filesystem::exists(path.string() + ".partial"));
  const absl::StatusOr<TensorDict> loaded = LoadTensorDict(path);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  ASSERT_EQ(loaded->size(), initial->size());
  for (size_t i = 0; i < initial->size(); ++i) {
    EXPECT_EQ((*loaded)[i].first, (*initial)[i].first);
    EXPECT_TRUE(at::equal((*loaded)[i].second, (*initial)[i].second)) << (*initial)[i].first;
  }
  HiVT model(Hivt64Options());
  EXPECT_TRUE(ApplyStateDict(*loaded, *model).ok());
  std::filesystem::remove(path);
  EXPECT_EQ(SaveTensorDict(*initial, "/nonexistent/dir/weights.pt").code(),
            absl::StatusCode::kUnavailable);
}

}  // namespace
}  // namespace hivt::model

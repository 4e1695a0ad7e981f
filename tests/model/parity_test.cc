// Parity of hivt::model with the official PyTorch HiVT on every reference fixture case.
#include "model/parity.h"

#include <filesystem>
#include <string>
#include <vector>

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include "model/fixture_cases.h"
#include "model/hivt_model.h"
#include "support/fixture_paths.h"

namespace hivt::model {
namespace {

using testing::FixtureCase;
using testing::FixtureCaseNames;

// The bound. float32 vs float64 of the reference differ by at most 2.6e-6 (config.json
// "checks"), so this leaves room for summation order only, not for a wrong term.
constexpr double kTolerance = 1e-4;

class ParityTest : public ::testing::TestWithParam<std::string> {};

// Without a single case directory gtest instantiates no ParityTest at all, and nothing skips. So
// the fixture root must hold the cases with the files LoadParityCase reads: every case when it is
// the shared one (always under CI, which runs with ../shared), else the bundled subset.
TEST(ParityFixturesTest, FixtureDirectoryIsPresent) {
  EXPECT_TRUE(::hivt::testing::HoldsTheFixtureSet("fixtures/hivt", "config.json",
                                                  {"a_hivt64_av1_single", "b_hivt64_av1_batch3",
                                                   "c_hivt128_av2_single", "d_hivt128_av2_real"}));
  for (const std::string& name : FixtureCaseNames()) {
    for (const char* file : {"config.json", "input.pt", "output.pt", "weights.pt"}) {
      EXPECT_TRUE(std::filesystem::exists(FixtureCase(name) / file)) << name << "/" << file;
    }
  }
}

TEST_P(ParityTest, EveryOutputAndIntermediateMatchesTheReference) {
  absl::StatusOr<ParityCase> parity_case = LoadParityCase(FixtureCase(GetParam()));
  ASSERT_TRUE(parity_case.ok()) << GetParam() << ": " << parity_case.status();
  absl::StatusOr<std::unique_ptr<HivtModel>> model =
      HivtModel::Create(parity_case->options, parity_case->weights_path);
  ASSERT_TRUE(model.ok()) << GetParam() << ": " << model.status();
  absl::StatusOr<HivtOutput> output = (*model)->ForwardWithIntermediates(parity_case->input);
  ASSERT_TRUE(output.ok()) << GetParam() << ": " << output.status();
  for (const TensorComparison& comparison :
       CompareWithReference(*output, parity_case->expected, kTolerance)) {
    EXPECT_TRUE(comparison.Passes(kTolerance))
        << GetParam() << " " << comparison.name << ": " << comparison.problem
        << " max_abs=" << comparison.max_abs_error;
  }
}

// Without intermediates the last temporal layer computes only the summary row; same outputs.
TEST_P(ParityTest, PlainForwardMatchesTheReference) {
  absl::StatusOr<ParityCase> parity_case = LoadParityCase(FixtureCase(GetParam()));
  ASSERT_TRUE(parity_case.ok()) << GetParam() << ": " << parity_case.status();
  absl::StatusOr<std::unique_ptr<HivtModel>> model =
      HivtModel::Create(parity_case->options, parity_case->weights_path);
  ASSERT_TRUE(model.ok()) << GetParam() << ": " << model.status();
  absl::StatusOr<HivtOutput> output = (*model)->Forward(parity_case->input);
  ASSERT_TRUE(output.ok()) << GetParam() << ": " << output.status();
  TensorDict finals;
  for (const auto& [name, tensor] : parity_case->expected) {
    if (name == "y_hat" || name == "pi") finals.emplace_back(name, tensor);
  }
  ASSERT_EQ(finals.size(), 2u) << GetParam();
  for (const TensorComparison& comparison : CompareWithReference(*output, finals, kTolerance)) {
    EXPECT_TRUE(comparison.Passes(kTolerance))
        << GetParam() << " " << comparison.name << ": " << comparison.problem
        << " max_abs=" << comparison.max_abs_error;
  }
}

// How many steps one agent-agent pass holds changes no number: the default budget, and tiny
// budgets (many passes in every encoder, one agent per temporal pass), give the reference
// outputs and intermediates, whatever the config's `parallel` says.
TEST_P(ParityTest, DefaultAndSmallPassesMatchTheReference) {
  absl::StatusOr<ParityCase> parity_case = LoadParityCase(FixtureCase(GetParam()));
  ASSERT_TRUE(parity_case.ok()) << GetParam() << ": " << parity_case.status();
  for (const bool small_passes : {false, true}) {
    HivtOptions options = parity_case->options;
    options.parallel = !small_passes;
    if (small_passes) {
      options.max_edges_per_pass = 97;
      options.max_local_rows_per_pass = 1;
    }
    absl::StatusOr<std::unique_ptr<HivtModel>> model =
        HivtModel::Create(options, parity_case->weights_path);
    ASSERT_TRUE(model.ok()) << GetParam() << ": " << model.status();
    absl::StatusOr<HivtOutput> output = (*model)->Forward(parity_case->input);
    ASSERT_TRUE(output.ok()) << GetParam() << ": " << output.status();
    EXPECT_LE(
        (output->y_hat - *FindTensor(parity_case->expected, "y_hat")).abs().max().item<double>(),
        kTolerance)
        << GetParam() << " small_passes=" << small_passes;
    EXPECT_LE((output->pi - *FindTensor(parity_case->expected, "pi")).abs().max().item<double>(),
              kTolerance)
        << GetParam() << " small_passes=" << small_passes;
    absl::StatusOr<HivtOutput> recorded = (*model)->ForwardWithIntermediates(parity_case->input);
    ASSERT_TRUE(recorded.ok()) << GetParam() << ": " << recorded.status();
    for (const TensorComparison& comparison :
         CompareWithReference(*recorded, parity_case->expected, kTolerance)) {
      EXPECT_TRUE(comparison.Passes(kTolerance))
          << GetParam() << " small_passes=" << small_passes << " " << comparison.name << ": "
          << comparison.problem << " max_abs=" << comparison.max_abs_error;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Fixtures, ParityTest, ::testing::ValuesIn(FixtureCaseNames()),
                         [](const ::testing::TestParamInfo<std::string>& param_info) {
                           return param_info.param;
                         });
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(ParityTest);

}  // namespace
}  // namespace hivt::model

// The training loop on the bundled real scenes with a small HiVT: the loss falls, every parameter
// learns, a resumed run ends with the same weights as an uninterrupted one, validation scores the
// forecast agents, and the autograd path computes the same forward as inference.
#include "training/trainer.h"

#include <algorithm>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <gtest/gtest.h>

#include "common/paths.h"
#include "inspect/scene_source.h"
#include "model/hivt.h"
#include "model/runtime.h"
#include "model/weights.h"
#include "scene/batching.h"

namespace hivt::training {
namespace {

model::HivtOptions SmallHivt() {
  model::HivtOptions options;
  options.embed_dim = 16;
  options.num_heads = 2;
  options.num_temporal_layers = 1;
  options.num_global_layers = 1;
  options.class_input = true;
  return options;
}

// Bit-for-bit repeatable runs want one intra-op thread, which the program sets (hivt-train
// --threads 1), not the trainer.
class OneIntraOpThread : public ::testing::Environment {
 public:
  void SetUp() override { model::ConfigureRuntime(1); }
};
[[maybe_unused]] const ::testing::Environment* const kOneIntraOpThread =
    ::testing::AddGlobalTestEnvironment(new OneIntraOpThread);

const std::vector<TrainingScene>& BundledScenes() {
  static const std::vector<TrainingScene>* scenes = [] {
    auto* out = new std::vector<TrainingScene>;
    for (const auto& entry : std::filesystem::directory_iterator(SourceDir() / "data/scenes")) {
      inspect::SceneSourceOptions options;
      options.scene_dir = entry.path();
      absl::StatusOr<std::unique_ptr<inspect::LoadedScene>> loaded = inspect::LoadScene(options);
      EXPECT_TRUE(loaded.ok()) << loaded.status();
      if (!loaded.ok()) continue;
      out->push_back(MakeTrainingScene(entry.path().filename().string(), (*loaded)->encoded,
                                       (*loaded)->scenario));
    }
    std::sort(out->begin(), out->end(),
              [](const TrainingScene& a, const TrainingScene& b) { return a.name < b.name; });
    return out;
  }();
  return *scenes;
}

TrainerOptions FastOptions(int epochs) {
  TrainerOptions options;
  options.epochs = epochs;
  options.batch_size = 2;
  options.learning_rate = 3e-3;
  options.seed = 11;
  return options;
}

void ExpectSameWeights(const model::TensorDict& a, const model::TensorDict& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].first, b[i].first);
    EXPECT_TRUE(at::equal(a[i].second, b[i].second)) << a[i].first;
  }
}

TEST(TrainerTest, MakeTrainingSceneKeepsCompleteFuturesPerNode) {
  const TrainingScene& scene = BundledScenes().front();
  ASSERT_EQ(scene.city_futures.size(), scene.encoded.meta.nodes.size());
  int focal = 0;
  for (size_t i = 0; i < scene.city_futures.size(); ++i) {
    EXPECT_TRUE(scene.city_futures[i].empty() || scene.city_futures[i].size() == 60u);
    if (scene.categories[i] == 3) {
      ++focal;
      EXPECT_EQ(scene.city_futures[i].size(), 60u) << "the focal agent is observed throughout";
    }
  }
  EXPECT_EQ(focal, 1);
}

TEST(TrainerTest, TrainingFitsOneSceneAndStopsAfterItsEpochs) {
  const std::vector<TrainingScene>& all = BundledScenes();
  const TrainingScene& smallest =
      *std::min_element(all.begin(), all.end(), [](const TrainingScene& a, const TrainingScene& b) {
        return a.encoded.num_nodes < b.encoded.num_nodes;
      });
  const std::vector<TrainingScene> one = {smallest};
  model::HivtOptions model_options = SmallHivt();
  model_options.dropout = 0.0;
  TrainerOptions options = FastOptions(40);
  options.learning_rate = 1e-2;
  absl::StatusOr<std::unique_ptr<Trainer>> trainer = Trainer::Create(model_options, options);
  ASSERT_TRUE(trainer.ok()) << trainer.status();
  std::vector<double> losses;
  for (int epoch = 0; epoch < options.epochs; ++epoch) {
    absl::StatusOr<EpochReport> report = (*trainer)->RunEpoch(one, {});
    ASSERT_TRUE(report.ok()) << report.status();
    EXPECT_EQ(report->epoch, epoch + 1);
    EXPECT_EQ(report->steps, 1);
    losses.push_back(report->train_loss);
  }
  EXPECT_LT(losses.back(), 0.7 * losses.front())
      << "first " << losses.front() << ", last " << losses.back();
  EXPECT_EQ((*trainer)->RunEpoch(one, {}).status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST(TrainerTest, CreatingATrainerLeavesTheProcessThreadCountAlone) {
  const int before = at::get_num_threads();
  absl::StatusOr<std::unique_ptr<Trainer>> trainer = Trainer::Create(SmallHivt(), FastOptions(1));
  ASSERT_TRUE(trainer.ok()) << trainer.status();
  EXPECT_EQ(at::get_num_threads(), before);
}

TEST(TrainerTest, EveryParameterLearnsFromOneStep) {
  TrainerOptions options = FastOptions(1);
  options.max_steps_per_epoch = 1;
  options.batch_size = 4;
  options.weight_decay = 0.0;  // a change can only come from a gradient
  absl::StatusOr<std::unique_ptr<Trainer>> trainer = Trainer::Create(SmallHivt(), options);
  ASSERT_TRUE(trainer.ok()) << trainer.status();
  const model::TensorDict before = (*trainer)->StateDict();
  ASSERT_TRUE((*trainer)->RunEpoch(BundledScenes(), {}).ok());
  const model::TensorDict after = (*trainer)->StateDict();
  ASSERT_EQ(before.size(), after.size());
  for (size_t i = 0; i < before.size(); ++i) {
    if (before[i].first == "local_encoder.temporal_encoder.attn_mask") continue;  // a buffer
    EXPECT_FALSE(at::equal(before[i].second, after[i].second)) << before[i].first << " unchanged";
  }
}

TEST(TrainerTest, AResumedRunEndsWithTheWeightsOfAnUninterruptedOne) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("hivt_trainer_" + std::to_string(getpid()));
  std::filesystem::remove_all(dir);
  absl::StatusOr<std::unique_ptr<Trainer>> straight = Trainer::Create(SmallHivt(), FastOptions(2));
  ASSERT_TRUE(straight.ok()) << straight.status();
  ASSERT_TRUE((*straight)->RunEpoch(BundledScenes(), {}).ok());
  ASSERT_TRUE((*straight)->RunEpoch(BundledScenes(), {}).ok());

  {
    absl::StatusOr<std::unique_ptr<Trainer>> first = Trainer::Create(SmallHivt(), FastOptions(2));
    ASSERT_TRUE(first.ok());
    ASSERT_TRUE((*first)->RunEpoch(BundledScenes(), {}).ok());
    ASSERT_TRUE((*first)->SaveCheckpoint(dir).ok());
  }
  absl::StatusOr<std::unique_ptr<Trainer>> resumed = Trainer::Create(SmallHivt(), FastOptions(2));
  ASSERT_TRUE(resumed.ok());
  ASSERT_TRUE((*resumed)->LoadCheckpoint(dir).ok());
  EXPECT_EQ((*resumed)->epochs_done(), 1);
  ASSERT_TRUE((*resumed)->RunEpoch(BundledScenes(), {}).ok());
  ExpectSameWeights((*resumed)->StateDict(), (*straight)->StateDict());

  // The saved weights are an official-format state_dict that the model loads strictly.
  absl::StatusOr<model::TensorDict> saved = model::LoadTensorDict(dir / "weights.pt");
  ASSERT_TRUE(saved.ok()) << saved.status();
  model::HiVT fresh(SmallHivt());
  EXPECT_TRUE(model::ApplyStateDict(*saved, *fresh).ok());

  TrainerOptions other_seed = FastOptions(2);
  other_seed.seed = 12;
  absl::StatusOr<std::unique_ptr<Trainer>> mismatched = Trainer::Create(SmallHivt(), other_seed);
  ASSERT_TRUE(mismatched.ok());
  EXPECT_EQ((*mismatched)->LoadCheckpoint(dir).code(), absl::StatusCode::kInvalidArgument);
  std::filesystem::remove_all(dir);
}

TEST(TrainerTest, ValidationScoresEveryForecastAgentWithACompleteFuture) {
  absl::StatusOr<std::unique_ptr<Trainer>> trainer = Trainer::Create(SmallHivt(), FastOptions(1));
  ASSERT_TRUE(trainer.ok());
  absl::StatusOr<ValidationMetrics> metrics = (*trainer)->Validate(BundledScenes());
  ASSERT_TRUE(metrics.ok()) << metrics.status();
  EXPECT_EQ(metrics->focal.count, static_cast<int>(BundledScenes().size()));
  EXPECT_GE(metrics->scored.count, metrics->focal.count);
  EXPECT_GE(metrics->all_eligible.count, metrics->scored.count);
  EXPECT_GT(metrics->vehicles.count, 0);
  EXPECT_GT(metrics->all_eligible.min_fde_m, 0.0);
  EXPECT_GT(metrics->loss, 0.0);
}

TEST(TrainerTest, TheAutogradForwardEqualsTheInferenceForward) {
  model::HivtOptions options = SmallHivt();
  options.dropout = 0.0;
  model::HiVT hivt(options);
  absl::StatusOr<model::TensorDict> weights = model::InitialStateDict(options, 5);
  ASSERT_TRUE(weights.ok());
  ASSERT_TRUE(model::ApplyStateDict(*weights, *hivt).ok());
  std::vector<scene::EncodedScene> encoded = {BundledScenes()[0].encoded,
                                              BundledScenes()[1].encoded};
  absl::StatusOr<scene::SceneBatch> batch = scene::CollateScenes(encoded);
  ASSERT_TRUE(batch.ok());
  hivt->train();
  const auto [train_y_hat, train_pi] = hivt->forward(batch->input, nullptr);
  ASSERT_TRUE(train_y_hat.requires_grad());
  at::NoGradGuard no_grad;
  hivt->eval();
  hivt->Pack();
  const auto [eval_y_hat, eval_pi] = hivt->forward(batch->input, nullptr);
  EXPECT_TRUE(at::allclose(train_y_hat.detach(), eval_y_hat, 1e-5, 1e-5));
  EXPECT_TRUE(at::allclose(train_pi.detach(), eval_pi, 1e-5, 1e-5));
}

}  // namespace
}  // namespace hivt::training

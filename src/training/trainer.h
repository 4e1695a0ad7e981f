// Trainer: HiVT trained with libtorch autograd as the official recipe does it (HivtLoss, AdamW
// with weight decay on Linear and attention weights only, a cosine learning-rate schedule per
// epoch), plus gradient clipping, seeded shuffling and dropout, checkpoints that resume to the
// same weights, and validation with the metrics hivt-client eval reports.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <absl/status/status.h>
#include <absl/status/statusor.h>
#include <absl/types/span.h>

#include "model/hivt_options.h"
#include "model/tensor_dict.h"
#include "scene/forecast_metrics.h"
#include "scene/preprocess.h"
#include "scene/scenario_csv.h"
#include "training/loss.h"

namespace hivt::training {

// One scene preprocessed once with its ground truth (y and the future padding mask are set).
struct TrainingScene {
  std::string name;  // where it came from, for logs
  scene::EncodedScene encoded;
  // Per node (encoded.meta.nodes order): the city-frame future when all kFutureSteps slots are
  // observed, else empty; and the AV2 object_category (-1 unknown).
  std::vector<std::vector<std::array<double, 2>>> city_futures;
  std::vector<int> categories;
};

// Pairs `encoded` (preprocessed from `scenario` with its ground truth) with the per-node truth
// that validation scores against.
TrainingScene MakeTrainingScene(std::string name, scene::EncodedScene encoded,
                                const scene::ScenarioFile& scenario);

struct TrainerOptions {
  int epochs = 64;
  int batch_size = 32;  // scenes per optimiser step
  double learning_rate = 5e-4;
  double weight_decay = 1e-4;
  int cosine_epochs = 0;        // T_max of the cosine schedule (eta_min 0); 0: epochs
  double clip_grad_norm = 5.0;  // max global L2 norm of the gradients; 0: no clipping
  uint64_t seed = 2022;         // initial weights, shuffling and dropout
  int max_steps_per_epoch = 0;  // 0: every batch; smoke runs take a few
  LocationLoss location_loss = LocationLoss::kLaplaceNll;  // kLaplaceNll: the reference's
  absl::Status Validate() const;
};

// Losses, and k = 6 metrics per agent group of docs/spec/preprocessing.md 12.
struct ValidationMetrics {
  double loss = 0.0;
  double regression = 0.0;
  double classification = 0.0;
  scene::MetricSummary focal;         // object_category 3
  scene::MetricSummary scored;        // object_category 2 or 3
  scene::MetricSummary all_eligible;  // every forecast node with a complete future
  scene::MetricSummary vehicles;      // all_eligible nodes of type vehicle
};

struct EpochReport {
  int epoch = 0;  // 1-based number of the epoch just finished
  double learning_rate = 0.0;
  int steps = 0;
  double train_loss = 0.0;  // means over the epoch's steps
  double train_regression = 0.0;
  double train_classification = 0.0;
  double seconds = 0.0;  // training and validation
  std::optional<ValidationMetrics> validation;
};

struct StepProgress {
  int epoch = 0;  // 1-based
  int epochs = 0;
  int step = 0;  // 1-based, within the epoch
  int steps = 0;
  double mean_loss = 0.0;  // over the epoch so far
  double epoch_seconds = 0.0;
};
using ProgressCallback = std::function<void(const StepProgress&)>;

class Trainer {
 public:
  // Starts from the official initialisation seeded with options.seed, or from `initial_weights`
  // (an official-format state_dict). Changes no process-wide setting: the program applies its
  // intra-op threads with model::ConfigureRuntime (model/runtime.h).
  static absl::StatusOr<std::unique_ptr<Trainer>> Create(
      const model::HivtOptions& model_options, const TrainerOptions& options,
      const model::TensorDict* initial_weights = nullptr);
  ~Trainer();
  Trainer(const Trainer&) = delete;
  Trainer& operator=(const Trainer&) = delete;

  // The next epoch over `train` (shuffled by seed and epoch number), then Validate(validation)
  // unless it is empty. FAILED_PRECONDITION once every epoch is done; INVALID_ARGUMENT for no
  // training scenes or a loss that is not finite (named with the batch's scenes).
  absl::StatusOr<EpochReport> RunEpoch(absl::Span<const TrainingScene> train,
                                       absl::Span<const TrainingScene> validation,
                                       const ProgressCallback& progress = {});
  absl::StatusOr<ValidationMetrics> Validate(absl::Span<const TrainingScene> scenes);

  // dir/weights.pt (official state_dict: what the server loads), dir/optimizer.pt and
  // dir/trainer.json (epochs done, seed, batch size); each file replaced atomically.
  absl::Status SaveCheckpoint(const std::filesystem::path& dir) const;
  // Continues from SaveCheckpoint's files; INVALID_ARGUMENT when they belong to another model
  // shape or another seed.
  absl::Status LoadCheckpoint(const std::filesystem::path& dir);

  int epochs_done() const;
  model::TensorDict StateDict() const;

 private:
  struct Impl;
  explicit Trainer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace hivt::training

#include "training/trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <numeric>
#include <random>
#include <sstream>
#include <system_error>
#include <utility>

#include <ATen/ATen.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_join.h>
#include <c10/util/Exception.h>
#include <nlohmann/json.hpp>
#include <torch/nn/modules/embedding.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/utils/clip_grad.h>
#include <torch/optim/adamw.h>
#include <torch/serialize.h>

#include "common/atomic_file.h"
#include "model/hivt.h"
#include "model/weights.h"
#include "scene/batching.h"
#include "scene/decode.h"
#include "training/loss.h"

namespace hivt::training {
namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// The reference's optimiser groups: weight decay on the weights of Linear layers and attention
// input projections, none on biases, LayerNorms, embedding tables and learned tokens.
struct ParameterGroups {
  std::vector<at::Tensor> decay;
  std::vector<at::Tensor> no_decay;
};

ParameterGroups GroupParameters(torch::nn::Module& model) {
  ParameterGroups groups;
  for (const auto& item : model.named_modules()) {
    const bool linear = item.value()->as<torch::nn::Linear>() != nullptr;
    for (const auto& parameter : item.value()->named_parameters(/*recurse=*/false)) {
      const bool decays =
          (linear && parameter.key() == "weight") || parameter.key() == "in_proj_weight";
      (decays ? groups.decay : groups.no_decay).push_back(parameter.value());
    }
  }
  return groups;
}

// CosineAnnealingLR's closed form with eta_min 0.
double CosineLearningRate(double base, int epoch, int period) {
  const double phase = static_cast<double>(std::min(epoch, period)) / period;
  return base * 0.5 * (1.0 + std::cos(M_PI * phase));
}

// Sums for the epoch means.
struct LossSums {
  double total = 0.0;
  double regression = 0.0;
  double classification = 0.0;
  int count = 0;
  void Add(const LossTerms& terms) {
    total += terms.total.item<double>();
    regression += terms.regression.item<double>();
    classification += terms.classification.item<double>();
    ++count;
  }
  double Mean(double sum) const { return count == 0 ? 0.0 : sum / count; }
};

absl::StatusOr<scene::SceneBatch> Collate(absl::Span<const TrainingScene> scenes,
                                          absl::Span<const size_t> order) {
  std::vector<scene::EncodedScene> encoded;
  encoded.reserve(order.size());
  for (size_t index : order) encoded.push_back(scenes[index].encoded);
  return scene::CollateScenes(encoded);
}

std::string SceneNames(absl::Span<const TrainingScene> scenes, absl::Span<const size_t> order) {
  std::vector<std::string> names;
  for (size_t index : order) names.push_back(scenes[index].name);
  return absl::StrJoin(names, ", ");
}

}  // namespace

TrainingScene MakeTrainingScene(std::string name, scene::EncodedScene encoded,
                                const scene::ScenarioFile& scenario) {
  TrainingScene out;
  out.name = std::move(name);
  for (const scene::SceneNode& node : encoded.meta.nodes) {
    const std::vector<scene::AgentState>& future = scenario.futures[node.input_index];
    std::vector<std::array<double, 2>> points;
    if (std::all_of(future.begin(), future.end(),
                    [](const scene::AgentState& state) { return state.valid; })) {
      for (const scene::AgentState& state : future) points.push_back({state.x_m, state.y_m});
    }
    out.city_futures.push_back(std::move(points));
    out.categories.push_back(scenario.object_categories[node.input_index]);
  }
  out.encoded = std::move(encoded);
  return out;
}

absl::Status TrainerOptions::Validate() const {
  auto invalid = [](const char* field, const char* why) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": ", why));
  };
  if (epochs < 1) return invalid("epochs", "must be at least 1");
  if (batch_size < 1) return invalid("batch_size", "must be at least 1");
  if (!(learning_rate > 0.0)) return invalid("learning_rate", "must be positive");
  if (!(weight_decay >= 0.0)) return invalid("weight_decay", "must not be negative");
  if (cosine_epochs < 0) return invalid("cosine_epochs", "must not be negative");
  if (!(clip_grad_norm >= 0.0)) return invalid("clip_grad_norm", "must not be negative");
  if (max_steps_per_epoch < 0) return invalid("max_steps_per_epoch", "must not be negative");
  return absl::OkStatus();
}

struct Trainer::Impl {
  Impl(const model::HivtOptions& hivt_options, const TrainerOptions& trainer_options,
       ParameterGroups groups, model::HiVT hivt)
      : model_options(hivt_options),
        options(trainer_options),
        model(std::move(hivt)),
        optimizer(MakeGroups(std::move(groups), trainer_options),
                  torch::optim::AdamWOptions(trainer_options.learning_rate)) {}

  static std::vector<torch::optim::OptimizerParamGroup> MakeGroups(ParameterGroups groups,
                                                                   const TrainerOptions& options) {
    std::vector<torch::optim::OptimizerParamGroup> out;
    out.emplace_back(
        std::move(groups.decay),
        std::make_unique<torch::optim::AdamWOptions>(
            torch::optim::AdamWOptions(options.learning_rate).weight_decay(options.weight_decay)));
    out.emplace_back(std::move(groups.no_decay),
                     std::make_unique<torch::optim::AdamWOptions>(
                         torch::optim::AdamWOptions(options.learning_rate).weight_decay(0.0)));
    return out;
  }

  // Forward and loss of one batch; the model's mode (train or eval) is the caller's.
  std::pair<LossTerms, std::pair<at::Tensor, at::Tensor>> Forward(const scene::SceneBatch& batch) {
    const model::HivtInput& input = batch.input;
    auto [y_hat, pi] = model->forward(input, nullptr);
    const at::Tensor target = TargetsInAgentFrames(input.y, input.rotate_angles);
    const at::Tensor valid =
        input.padding_mask.narrow(1, model_options.historical_steps, model_options.future_steps)
            .logical_not();
    return {HivtLoss(y_hat, pi, target, valid, options.location_loss), {y_hat, pi}};
  }

  model::HivtOptions model_options;
  TrainerOptions options;
  model::HiVT model;
  torch::optim::AdamW optimizer;
  int epochs_done = 0;
};

Trainer::Trainer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Trainer::~Trainer() = default;

absl::StatusOr<std::unique_ptr<Trainer>> Trainer::Create(const model::HivtOptions& model_options,
                                                         const TrainerOptions& options,
                                                         const model::TensorDict* initial_weights) {
  if (absl::Status status = model_options.Validate(); !status.ok()) return status;
  if (absl::Status status = options.Validate(); !status.ok()) return status;
  if (model_options.device != "cpu") {
    return absl::UnimplementedError("training runs on the CPU only (model.device: cpu)");
  }
  try {
    model::TensorDict weights;
    if (initial_weights == nullptr) {
      absl::StatusOr<model::TensorDict> initial =
          model::InitialStateDict(model_options, options.seed);
      if (!initial.ok()) return initial.status();
      weights = *std::move(initial);
    } else {
      weights = *initial_weights;
    }
    model::HiVT hivt(model_options);
    if (absl::Status status = model::ApplyStateDict(weights, *hivt); !status.ok()) return status;
    ParameterGroups groups = GroupParameters(*hivt);
    return std::unique_ptr<Trainer>(new Trainer(
        std::make_unique<Impl>(model_options, options, std::move(groups), std::move(hivt))));
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("trainer: ", e.what_without_backtrace()));
  }
}

absl::StatusOr<EpochReport> Trainer::RunEpoch(absl::Span<const TrainingScene> train,
                                              absl::Span<const TrainingScene> validation,
                                              const ProgressCallback& progress) {
  Impl& impl = *impl_;
  const TrainerOptions& options = impl.options;
  if (impl.epochs_done >= options.epochs) {
    return absl::FailedPreconditionError(absl::StrCat("all ", options.epochs, " epochs are done"));
  }
  if (train.empty()) return absl::InvalidArgumentError("no training scenes");
  const Clock::time_point start = Clock::now();
  EpochReport report;
  report.epoch = impl.epochs_done + 1;
  const int period = options.cosine_epochs > 0 ? options.cosine_epochs : options.epochs;
  report.learning_rate = CosineLearningRate(options.learning_rate, impl.epochs_done, period);
  for (torch::optim::OptimizerParamGroup& group : impl.optimizer.param_groups()) {
    static_cast<torch::optim::AdamWOptions&>(group.options()).lr(report.learning_rate);
  }

  // Shuffling and dropout depend on the seed and the epoch only, so a resumed run repeats them.
  std::vector<size_t> order(train.size());
  std::iota(order.begin(), order.end(), 0);
  std::mt19937_64 shuffle(options.seed * 1000003 + static_cast<uint64_t>(report.epoch));
  std::shuffle(order.begin(), order.end(), shuffle);
  at::manual_seed(options.seed * 7919 + static_cast<uint64_t>(report.epoch));

  const size_t batch_size = static_cast<size_t>(options.batch_size);
  int steps = static_cast<int>((order.size() + batch_size - 1) / batch_size);
  if (options.max_steps_per_epoch > 0) steps = std::min(steps, options.max_steps_per_epoch);
  LossSums sums;
  try {
    impl.model->train();
    for (int step = 0; step < steps; ++step) {
      const size_t first = static_cast<size_t>(step) * batch_size;
      const absl::Span<const size_t> batch_order =
          absl::MakeConstSpan(order).subspan(first, std::min(batch_size, order.size() - first));
      absl::StatusOr<scene::SceneBatch> batch = Collate(train, batch_order);
      if (!batch.ok()) return batch.status();
      impl.optimizer.zero_grad();
      LossTerms terms = impl.Forward(*batch).first;
      if (!std::isfinite(terms.total.item<double>())) {
        return absl::InvalidArgumentError(absl::StrCat("epoch ", report.epoch, " step ", step + 1,
                                                       ": loss is not finite (scenes ",
                                                       SceneNames(train, batch_order), ")"));
      }
      terms.total.backward();
      if (options.clip_grad_norm > 0.0) {
        torch::nn::utils::clip_grad_norm_(impl.model->parameters(), options.clip_grad_norm);
      }
      impl.optimizer.step();
      sums.Add(terms);
      if (progress) {
        progress(StepProgress{report.epoch, options.epochs, step + 1, steps, sums.Mean(sums.total),
                              SecondsSince(start)});
      }
    }
  } catch (const c10::Error& e) {
    return absl::InternalError(
        absl::StrCat("epoch ", report.epoch, ": ", e.what_without_backtrace()));
  }
  impl.epochs_done = report.epoch;
  report.steps = steps;
  report.train_loss = sums.Mean(sums.total);
  report.train_regression = sums.Mean(sums.regression);
  report.train_classification = sums.Mean(sums.classification);
  if (!validation.empty()) {
    absl::StatusOr<ValidationMetrics> metrics = Validate(validation);
    if (!metrics.ok()) return metrics.status();
    report.validation = *std::move(metrics);
  }
  report.seconds = SecondsSince(start);
  return report;
}

absl::StatusOr<ValidationMetrics> Trainer::Validate(absl::Span<const TrainingScene> scenes) {
  Impl& impl = *impl_;
  ValidationMetrics metrics;
  LossSums sums;
  scene::MetricAccumulator focal, scored, all, vehicles;
  try {
    at::NoGradGuard no_grad;
    impl.model->eval();
    impl.model->Pack();
    const size_t batch_size = static_cast<size_t>(impl.options.batch_size);
    std::vector<size_t> order(scenes.size());
    std::iota(order.begin(), order.end(), 0);
    for (size_t first = 0; first < scenes.size(); first += batch_size) {
      const absl::Span<const size_t> batch_order =
          absl::MakeConstSpan(order).subspan(first, std::min(batch_size, scenes.size() - first));
      absl::StatusOr<scene::SceneBatch> batch = Collate(scenes, batch_order);
      if (!batch.ok()) return batch.status();
      auto [terms, outputs] = impl.Forward(*batch);
      const auto& [y_hat, pi] = outputs;
      sums.Add(terms);
      if (!at::isfinite(y_hat).all().item<bool>() || !at::isfinite(pi).all().item<bool>()) {
        return absl::InternalError(absl::StrCat("validation: non-finite output (scenes ",
                                                SceneNames(scenes, batch_order), ")"));
      }
      int64_t first_node = 0;
      for (size_t b = 0; b < batch_order.size(); ++b) {
        const TrainingScene& truth = scenes[batch_order[b]];
        const scene::SceneMeta& meta = batch->scenes[b];
        const int64_t nodes = static_cast<int64_t>(meta.nodes.size());
        absl::StatusOr<scene::SceneForecast> decoded = scene::DecodeScene(
            meta, y_hat.narrow(1, first_node, nodes), pi.narrow(0, first_node, nodes));
        if (!decoded.ok()) return decoded.status();
        first_node += nodes;
        for (const scene::AgentForecast& forecast : decoded->agents) {
          const auto node = std::find_if(
              meta.nodes.begin(), meta.nodes.end(),
              [&](const scene::SceneNode& n) { return n.track_id == forecast.track_id; });
          if (node == meta.nodes.end()) continue;
          const size_t index = static_cast<size_t>(node - meta.nodes.begin());
          if (truth.city_futures[index].empty()) continue;
          const scene::AgentScore score =
              scene::ScoreAgent(forecast, truth.city_futures[index], /*k=*/6);
          all.Add(score);
          if (node->object_type == scene::ObjectType::kVehicle) vehicles.Add(score);
          if (truth.categories[index] >= 2) scored.Add(score);
          if (truth.categories[index] == 3) focal.Add(score);
        }
      }
    }
  } catch (const c10::Error& e) {
    impl.model->train();
    return absl::InternalError(absl::StrCat("validation: ", e.what_without_backtrace()));
  }
  impl.model->train();
  metrics.loss = sums.Mean(sums.total);
  metrics.regression = sums.Mean(sums.regression);
  metrics.classification = sums.Mean(sums.classification);
  metrics.focal = focal.Summary();
  metrics.scored = scored.Summary();
  metrics.all_eligible = all.Summary();
  metrics.vehicles = vehicles.Summary();
  return metrics;
}

absl::Status Trainer::SaveCheckpoint(const std::filesystem::path& dir) const {
  std::error_code error;
  std::filesystem::create_directories(dir, error);
  if (error) return absl::UnavailableError(absl::StrCat(dir.string(), ": ", error.message()));
  if (absl::Status status = model::SaveTensorDict(StateDict(), dir / "weights.pt"); !status.ok()) {
    return status;
  }
  std::ostringstream optimizer;
  try {
    torch::save(impl_->optimizer, optimizer);
  } catch (const c10::Error& e) {
    return absl::InternalError(
        absl::StrCat((dir / "optimizer.pt").string(), ": ", e.what_without_backtrace()));
  }
  if (absl::Status status = WriteFileAtomically(dir / "optimizer.pt", optimizer.str());
      !status.ok()) {
    return status;
  }
  const nlohmann::json state = {{"epochs_done", impl_->epochs_done},
                                {"seed", impl_->options.seed},
                                {"batch_size", impl_->options.batch_size}};
  return WriteFileAtomically(dir / "trainer.json", state.dump(2) + "\n");
}

absl::Status Trainer::LoadCheckpoint(const std::filesystem::path& dir) {
  Impl& impl = *impl_;
  nlohmann::json state;
  {
    std::ifstream in(dir / "trainer.json");
    if (!in)
      return absl::NotFoundError(absl::StrCat((dir / "trainer.json").string(), ": cannot open"));
    state = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  }
  if (state.is_discarded() || !state.contains("epochs_done") ||
      !state["epochs_done"].is_number_integer()) {
    return absl::InvalidArgumentError(absl::StrCat((dir / "trainer.json").string(),
                                                   ": not a trainer state (epochs_done missing)"));
  }
  if (state.value("seed", uint64_t{0}) != impl.options.seed) {
    return absl::InvalidArgumentError(absl::StrCat(
        (dir / "trainer.json").string(), ": seed ", state.value("seed", uint64_t{0}),
        " in the checkpoint, ", impl.options.seed, " asked for: resume with the same seed"));
  }
  absl::StatusOr<model::TensorDict> weights = model::LoadTensorDict(dir / "weights.pt");
  if (!weights.ok()) return weights.status();
  if (absl::Status status = model::ApplyStateDict(*weights, *impl.model); !status.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat((dir / "weights.pt").string(), ": ", status.message()));
  }
  try {
    torch::load(impl.optimizer, (dir / "optimizer.pt").string());
  } catch (const c10::Error& e) {
    return absl::InvalidArgumentError(
        absl::StrCat((dir / "optimizer.pt").string(), ": ", e.what_without_backtrace()));
  }
  impl.epochs_done = state["epochs_done"].get<int>();
  return absl::OkStatus();
}

int Trainer::epochs_done() const { return impl_->epochs_done; }

model::TensorDict Trainer::StateDict() const {
  model::TensorDict dict;
  for (const auto& item : impl_->model->named_parameters()) {
    dict.emplace_back(item.key(), item.value().detach().clone());
  }
  for (const auto& item : impl_->model->named_buffers()) {
    dict.emplace_back(item.key(), item.value().detach().clone());
  }
  return dict;
}

}  // namespace hivt::training

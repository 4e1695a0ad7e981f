#include "model/hivt_model.h"

#include <algorithm>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_join.h>
#include <absl/strings/string_view.h>
#include <c10/core/InferenceMode.h>
#include <c10/util/Exception.h>
#include <torch/cuda.h>

#include "common/status_macros.h"
#include "model/batching.h"
#include "model/hivt.h"
#include "model/weights.h"

namespace hivt::model {
namespace {

absl::Status InvalidInput(absl::string_view field, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat("input.", field, ": ", what));
}

// `tensor` is defined, of `dtype`, with `dims` dimensions whose sizes match `sizes` where
// `sizes` is not -1.
absl::Status CheckTensor(absl::string_view field, const at::Tensor& tensor, at::ScalarType dtype,
                         std::vector<int64_t> sizes) {
  if (!tensor.defined()) return InvalidInput(field, "missing");
  if (tensor.scalar_type() != dtype) {
    return InvalidInput(field, absl::StrCat("dtype ", c10::toString(tensor.scalar_type()),
                                            ", expected ", c10::toString(dtype)));
  }
  bool matches = tensor.dim() == static_cast<int64_t>(sizes.size());
  for (size_t d = 0; matches && d < sizes.size(); ++d) {
    matches = sizes[d] < 0 || tensor.size(static_cast<int64_t>(d)) == sizes[d];
  }
  if (!matches) {
    std::vector<std::string> expected;
    for (int64_t size : sizes) expected.push_back(size < 0 ? "*" : std::to_string(size));
    return InvalidInput(field, absl::StrCat("shape ", Shape(tensor), ", expected [",
                                            absl::StrJoin(expected, ", "), "]"));
  }
  return absl::OkStatus();
}

// Every value of the integer tensor `tensor` lies in [0, limit).
absl::Status CheckRange(absl::string_view field, const at::Tensor& tensor, int64_t limit) {
  if (tensor.numel() == 0) return absl::OkStatus();
  const auto [min, max] = at::aminmax(tensor);
  const int64_t lo = min.item<int64_t>();
  const int64_t hi = max.item<int64_t>();
  if (lo < 0 || hi >= limit) {
    return InvalidInput(field,
                        absl::StrCat("values in [", lo, ", ", hi, "], expected [0, ", limit, ")"));
  }
  return absl::OkStatus();
}

absl::Status CheckCategorical(absl::string_view field, const at::Tensor& tensor, int64_t lanes,
                              int64_t limit) {
  if (!tensor.defined()) return InvalidInput(field, "missing");
  if (at::isFloatingType(tensor.scalar_type()) || tensor.scalar_type() == at::kBool ||
      tensor.dim() != 1 || tensor.size(0) != lanes) {
    return InvalidInput(field,
                        absl::StrCat("expected [", lanes, "] integers, got ",
                                     c10::toString(tensor.scalar_type()), " ", Shape(tensor)));
  }
  return CheckRange(field, tensor.to(at::kLong), limit);
}

// Cuts scenes of `agents` agents each into at most `max_groups` runs of whole scenes with about
// equal agent counts: the index of each run's first scene, then agents.size().
std::vector<size_t> SceneGroups(const std::vector<int64_t>& agents, int max_groups) {
  const size_t num_groups = std::min<size_t>(std::max(max_groups, 1), agents.size());
  std::vector<int64_t> offsets{0};
  for (const int64_t count : agents) offsets.push_back(offsets.back() + count);
  const int64_t total = offsets.back();
  std::vector<size_t> groups{0};
  for (size_t g = 1; g < num_groups; ++g) {
    const int64_t share = total * static_cast<int64_t>(g) / static_cast<int64_t>(num_groups);
    size_t scene = groups.back() + 1;
    while (scene < agents.size() - (num_groups - g) && offsets[scene] < share) ++scene;
    groups.push_back(scene);
  }
  groups.push_back(agents.size());
  return groups;
}

// What the forward reads of `scene`, to batch: the history steps of positions and padding_mask
// (which may hold the future too), not the training target y. Scenes with and without future
// steps then batch together, and a group copies no more than its forward reads.
HivtInput ForwardFields(const HivtInput& scene, int64_t steps) {
  HivtInput fields = scene;
  fields.positions = scene.positions.narrow(1, 0, steps);
  fields.padding_mask = scene.padding_mask.narrow(1, 0, steps);
  fields.y = at::Tensor();
  return fields;
}

bool AllFinite(const at::Tensor& tensor) { return at::isfinite(tensor).all().item<bool>(); }

HivtInput ToDevice(const HivtInput& input, const at::Device& device) {
  const auto move = [&device](const at::Tensor& tensor) {
    return tensor.defined() ? tensor.to(device) : tensor;
  };
  HivtInput moved;
  moved.x = move(input.x);
  moved.positions = move(input.positions);
  moved.edge_index = move(input.edge_index);
  moved.padding_mask = move(input.padding_mask);
  moved.bos_mask = move(input.bos_mask);
  moved.rotate_angles = move(input.rotate_angles);
  moved.lane_vectors = move(input.lane_vectors);
  moved.is_intersections = move(input.is_intersections);
  moved.turn_directions = move(input.turn_directions);
  moved.traffic_controls = move(input.traffic_controls);
  moved.lane_actor_index = move(input.lane_actor_index);
  moved.lane_actor_vectors = move(input.lane_actor_vectors);
  moved.agent_type = move(input.agent_type);
  moved.ptr = input.ptr;
  moved.y = input.y;  // training target: the forward never reads it
  return moved;
}

}  // namespace

struct HivtModel::Impl {
  // y_hat and pi of `input` (validated) on the CPU, and the intermediates when asked for.
  // Not const: HiVTImpl::forward is not, although it only reads the weights.
  std::pair<at::Tensor, at::Tensor> Forward(const HivtInput& input, TensorDict* intermediates) {
    auto [y_hat, pi] = module->forward(ToDevice(input, device), intermediates);
    return {y_hat.cpu(), pi.cpu()};
  }

  at::Device device{at::kCPU};
  HiVT module{nullptr};
};

absl::Status ValidateInput(const HivtInput& input, const HivtOptions& options) {
  const int64_t steps = options.historical_steps;
  HIVT_RETURN_IF_ERROR(CheckTensor("x", input.x, at::kFloat, {-1, steps, 2}));
  const int64_t agents = input.x.size(0);
  if (agents == 0) return InvalidInput("x", "no agents");
  HIVT_RETURN_IF_ERROR(CheckTensor("positions", input.positions, at::kFloat, {agents, -1, 2}));
  if (input.positions.size(1) < steps) {
    return InvalidInput("positions", absl::StrCat("has ", input.positions.size(1),
                                                  " steps, the history needs ", steps));
  }
  HIVT_RETURN_IF_ERROR(CheckTensor("edge_index", input.edge_index, at::kLong, {2, -1}));
  HIVT_RETURN_IF_ERROR(CheckRange("edge_index", input.edge_index, agents));
  HIVT_RETURN_IF_ERROR(CheckTensor("padding_mask", input.padding_mask, at::kBool, {agents, -1}));
  if (input.padding_mask.size(1) < steps) {
    return InvalidInput("padding_mask", absl::StrCat("has ", input.padding_mask.size(1),
                                                     " steps, the history needs ", steps));
  }
  HIVT_RETURN_IF_ERROR(CheckTensor("bos_mask", input.bos_mask, at::kBool, {agents, steps}));
  if (options.rotate) {
    HIVT_RETURN_IF_ERROR(CheckTensor("rotate_angles", input.rotate_angles, at::kFloat, {agents}));
  }
  HIVT_RETURN_IF_ERROR(CheckTensor("lane_vectors", input.lane_vectors, at::kFloat, {-1, 2}));
  const int64_t lanes = input.lane_vectors.size(0);
  HIVT_RETURN_IF_ERROR(CheckCategorical("is_intersections", input.is_intersections, lanes, 2));
  HIVT_RETURN_IF_ERROR(CheckCategorical("turn_directions", input.turn_directions, lanes, 3));
  HIVT_RETURN_IF_ERROR(CheckCategorical("traffic_controls", input.traffic_controls, lanes, 2));
  HIVT_RETURN_IF_ERROR(CheckTensor("lane_actor_index", input.lane_actor_index, at::kLong, {2, -1}));
  const int64_t pairs = input.lane_actor_index.size(1);
  HIVT_RETURN_IF_ERROR(CheckRange("lane_actor_index[0]", input.lane_actor_index[0], lanes));
  HIVT_RETURN_IF_ERROR(CheckRange("lane_actor_index[1]", input.lane_actor_index[1], agents));
  HIVT_RETURN_IF_ERROR(
      CheckTensor("lane_actor_vectors", input.lane_actor_vectors, at::kFloat, {pairs, 2}));
  if (options.class_input) {
    HIVT_RETURN_IF_ERROR(CheckTensor("agent_type", input.agent_type, at::kLong, {agents}));
    HIVT_RETURN_IF_ERROR(CheckRange("agent_type", input.agent_type, options.num_classes));
  }
  return absl::OkStatus();
}

HivtModel::HivtModel(const HivtOptions& options, std::unique_ptr<Impl> impl)
    : options_(options), impl_(std::move(impl)) {}

HivtModel::~HivtModel() = default;

absl::StatusOr<std::unique_ptr<HivtModel>> HivtModel::Create(
    const HivtOptions& options, const std::filesystem::path& weights_path) {
  HIVT_RETURN_IF_ERROR(options.Validate());
  absl::StatusOr<TensorDict> state_dict = LoadTensorDict(weights_path);
  if (!state_dict.ok()) return state_dict.status();
  absl::StatusOr<std::unique_ptr<HivtModel>> model = Create(options, *state_dict);
  if (!model.ok()) {
    return absl::Status(model.status().code(),
                        absl::StrCat(weights_path.string(), ": ", model.status().message()));
  }
  return model;
}

absl::StatusOr<std::unique_ptr<HivtModel>> HivtModel::Create(const HivtOptions& options,
                                                             const TensorDict& state_dict) {
  HIVT_RETURN_IF_ERROR(options.Validate());
  try {
    auto impl = std::make_unique<Impl>();
    impl->device = at::Device(options.device);
    if (impl->device.is_cuda() && !torch::cuda::is_available()) {
      return absl::FailedPreconditionError(
          absl::StrCat("model.device: ", options.device,
                       " requested, but this libtorch has no usable CUDA device"));
    }
    impl->module = HiVT(options);
    HIVT_RETURN_IF_ERROR(ApplyStateDict(state_dict, *impl->module));
    impl->module->eval();
    impl->module->to(impl->device);
    impl->module->Pack();
    return std::unique_ptr<HivtModel>(new HivtModel(options, std::move(impl)));
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("model: ", e.what_without_backtrace()));
  }
}

absl::StatusOr<HivtOutput> HivtModel::Forward(const HivtInput& input) const {
  return Run(input, /*with_intermediates=*/false);
}

absl::StatusOr<HivtOutput> HivtModel::ForwardWithIntermediates(const HivtInput& input) const {
  return Run(input, /*with_intermediates=*/true);
}

absl::StatusOr<HivtOutput> HivtModel::Run(const HivtInput& input, bool with_intermediates) const {
  try {
    c10::InferenceMode guard;
    HIVT_RETURN_IF_ERROR(ValidateInput(input, options_));
    HivtOutput output;
    std::tie(output.y_hat, output.pi) =
        impl_->Forward(input, with_intermediates ? &output.intermediates : nullptr);
    for (auto& [name, tensor] : output.intermediates) tensor = tensor.cpu();
    return output;
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("model forward: ", e.what_without_backtrace()));
  }
}

std::vector<absl::StatusOr<HivtOutput>> HivtModel::ForwardScenes(
    absl::Span<const HivtInput> scenes) const {
  c10::InferenceMode guard;
  std::vector<absl::StatusOr<HivtOutput>> results(scenes.size());
  std::vector<size_t> valid;  // the scenes that go forward, in order
  std::vector<int64_t> agents;
  for (size_t s = 0; s < scenes.size(); ++s) {
    absl::Status status;
    try {
      status = ValidateInput(scenes[s], options_);
    } catch (const c10::Error& e) {
      status = absl::InvalidArgumentError(absl::StrCat("input: ", e.what_without_backtrace()));
    }
    if (!status.ok()) {
      results[s] = std::move(status);
      continue;
    }
    valid.push_back(s);
    agents.push_back(scenes[s].x.size(0));
  }
  if (valid.empty()) return results;

  // One group of whole scenes per thread, each forward on a thread of its own: scenes are
  // independent graphs, and one thread per forward keeps each operation's work in one core's
  // cache instead of splitting small operations across cores.
  const std::vector<size_t> groups =
      SceneGroups(agents, impl_->device.is_cpu() ? at::get_num_threads() : 1);
  const int64_t num_groups = static_cast<int64_t>(groups.size()) - 1;
  std::vector<absl::StatusOr<std::pair<at::Tensor, at::Tensor>>> outputs(num_groups);
  const auto run_group = [&](int64_t g) {
    try {
      c10::InferenceMode worker_guard;  // per thread
      if (groups[g + 1] - groups[g] == 1) {
        outputs[g] = impl_->Forward(scenes[valid[groups[g]]], nullptr);
        return;
      }
      std::vector<HivtInput> members;
      for (size_t v = groups[g]; v < groups[g + 1]; ++v) {
        members.push_back(ForwardFields(scenes[valid[v]], options_.historical_steps));
      }
      absl::StatusOr<HivtInput> input = BatchInputs(members);
      if (!input.ok()) {
        outputs[g] = absl::InternalError(absl::StrCat("model forward: ", input.status().message()));
        return;
      }
      outputs[g] = impl_->Forward(*input, nullptr);
    } catch (const c10::Error& e) {
      outputs[g] = absl::InternalError(absl::StrCat("model forward: ", e.what_without_backtrace()));
    }
  };
  if (num_groups == 1) {
    run_group(0);
  } else {
    at::parallel_for(0, num_groups, 1, [&](int64_t begin, int64_t end) {
      for (int64_t g = begin; g < end; ++g) run_group(g);
    });
  }

  // Each scene's rows of its group's output, in the group's order.
  for (int64_t g = 0; g < num_groups; ++g) {
    int64_t first_agent = 0;
    for (size_t v = groups[g]; v < groups[g + 1]; ++v) {
      absl::StatusOr<HivtOutput>& result = results[valid[v]];
      if (!outputs[g].ok()) {
        result = outputs[g].status();
        continue;
      }
      const auto& [y_hat, pi] = *outputs[g];
      HivtOutput output;
      output.y_hat = y_hat.narrow(1, first_agent, agents[v]);
      output.pi = pi.narrow(0, first_agent, agents[v]);
      first_agent += agents[v];
      if (AllFinite(output.y_hat) && AllFinite(output.pi)) {
        result = std::move(output);
      } else {
        result = absl::InternalError("model forward: non-finite output for this scene");
      }
    }
  }
  return results;
}

}  // namespace hivt::model

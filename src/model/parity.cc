#include "model/parity.h"

#include <fstream>
#include <set>

#include <ATen/ATen.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/string_view.h>
#include <c10/core/InferenceMode.h>
#include <c10/util/Exception.h>
#include <nlohmann/json.hpp>

#include "common/status_macros.h"

namespace hivt::model {
namespace {

const at::Tensor* FindOutput(const HivtOutput& output, absl::string_view name) {
  if (name == "y_hat") return &output.y_hat;
  if (name == "pi") return &output.pi;
  return FindTensor(output.intermediates, name);
}

}  // namespace

absl::StatusOr<HivtOptions> OptionsFromFixtureConfig(const std::filesystem::path& config_path) {
  std::ifstream in(config_path);
  if (!in) return absl::NotFoundError(absl::StrCat(config_path.string(), ": cannot open"));
  HivtOptions options;
  const std::string where = config_path.string();
  std::string key;
  try {
    const nlohmann::json config = nlohmann::json::parse(in);
    if (!config.contains("model") || !config["model"].is_object()) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": model: missing object"));
    }
    const nlohmann::json& model = config["model"];
    bool has_map_radius = false;
    for (const auto& [name, value] : model.items()) {
      key = name;
      if (name == "historical_steps") {
        options.historical_steps = value.get<int64_t>();
      } else if (name == "future_steps") {
        options.future_steps = value.get<int64_t>();
      } else if (name == "num_modes") {
        options.num_modes = value.get<int64_t>();
      } else if (name == "rotate") {
        options.rotate = value.get<bool>();
      } else if (name == "node_dim") {
        options.node_dim = value.get<int64_t>();
      } else if (name == "edge_dim") {
        options.edge_dim = value.get<int64_t>();
      } else if (name == "embed_dim") {
        options.embed_dim = value.get<int64_t>();
      } else if (name == "num_heads") {
        options.num_heads = value.get<int64_t>();
      } else if (name == "num_temporal_layers") {
        options.num_temporal_layers = value.get<int64_t>();
      } else if (name == "num_global_layers") {
        options.num_global_layers = value.get<int64_t>();
      } else if (name == "local_radius") {
        options.local_radius = value.get<double>();
      } else if (name == "map_radius") {
        options.map_radius = value.get<double>();
        has_map_radius = true;
      } else if (name == "parallel") {
        options.parallel = value.get<bool>();
      } else if (name == "class_input") {
        options.class_input = value.get<bool>();
      } else if (name == "num_classes") {
        options.num_classes = value.get<int64_t>();
      } else if (name == "dropout") {
        options.dropout = value.get<double>();
      } else {
        return absl::InvalidArgumentError(absl::StrCat(where, ": model.", name, ": unknown key"));
      }
    }
    if (!has_map_radius) options.map_radius = options.local_radius;
  } catch (const nlohmann::json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(
        where, key.empty() ? std::string() : absl::StrCat(": model.", key), ": ", e.what()));
  }
  if (absl::Status status = options.Validate(); !status.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": ", status.message()));
  }
  return options;
}

absl::StatusOr<HivtInput> InputFromTensorDict(const TensorDict& dict) {
  HivtInput input;
  const auto required = [&dict](absl::string_view name, at::Tensor& field) -> absl::Status {
    const at::Tensor* tensor = FindTensor(dict, name);
    if (tensor == nullptr) return absl::InvalidArgumentError(absl::StrCat(name, ": missing"));
    field = tensor->contiguous();
    return absl::OkStatus();
  };
  const auto optional = [&dict](absl::string_view name, at::Tensor& field) {
    if (const at::Tensor* tensor = FindTensor(dict, name)) field = tensor->contiguous();
  };
  HIVT_RETURN_IF_ERROR(required("x", input.x));
  HIVT_RETURN_IF_ERROR(required("positions", input.positions));
  HIVT_RETURN_IF_ERROR(required("edge_index", input.edge_index));
  HIVT_RETURN_IF_ERROR(required("padding_mask", input.padding_mask));
  HIVT_RETURN_IF_ERROR(required("bos_mask", input.bos_mask));
  HIVT_RETURN_IF_ERROR(required("rotate_angles", input.rotate_angles));
  HIVT_RETURN_IF_ERROR(required("lane_vectors", input.lane_vectors));
  HIVT_RETURN_IF_ERROR(required("is_intersections", input.is_intersections));
  HIVT_RETURN_IF_ERROR(required("turn_directions", input.turn_directions));
  HIVT_RETURN_IF_ERROR(required("traffic_controls", input.traffic_controls));
  HIVT_RETURN_IF_ERROR(required("lane_actor_index", input.lane_actor_index));
  HIVT_RETURN_IF_ERROR(required("lane_actor_vectors", input.lane_actor_vectors));
  optional("agent_type", input.agent_type);
  optional("ptr", input.ptr);
  optional("y", input.y);
  return input;
}

absl::StatusOr<ParityCase> LoadParityCase(const std::filesystem::path& dir) {
  ParityCase parity_case;
  HIVT_ASSIGN_OR_RETURN(parity_case.options, OptionsFromFixtureConfig(dir / "config.json"));
  HIVT_ASSIGN_OR_RETURN(const TensorDict input, LoadTensorDict(dir / "input.pt"));
  absl::StatusOr<HivtInput> parsed = InputFromTensorDict(input);
  if (!parsed.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat((dir / "input.pt").string(), ": ", parsed.status().message()));
  }
  parity_case.input = *std::move(parsed);
  HIVT_ASSIGN_OR_RETURN(parity_case.expected, LoadTensorDict(dir / "output.pt"));
  parity_case.weights_path = dir / "weights.pt";
  return parity_case;
}

std::vector<TensorComparison> CompareWithReference(const HivtOutput& output,
                                                   const TensorDict& expected, double atol) {
  c10::InferenceMode guard;
  std::vector<TensorComparison> comparisons;
  for (const auto& [name, reference] : expected) {
    TensorComparison comparison;
    comparison.name = name;
    const at::Tensor* ours = FindOutput(output, name);
    if (ours == nullptr || !ours->defined()) {
      comparison.problem = "not produced";
    } else if (ours->sizes() != reference.sizes()) {
      comparison.problem = absl::StrCat("shape ", Shape(*ours), ", reference ", Shape(reference));
    } else if (ours->is_floating_point() != reference.is_floating_point()) {
      comparison.problem = absl::StrCat("dtype ", c10::toString(ours->scalar_type()),
                                        ", reference ", c10::toString(reference.scalar_type()));
    } else if (reference.numel() > 0) {
      const at::Tensor ref = reference.to(at::kDouble);
      const at::Tensor diff = (ours->to(at::kDouble) - ref).abs();
      comparison.max_abs_error = diff.max().item<double>();
      comparison.max_rel_error = (diff / (ref.abs() + atol)).max().item<double>();
      if (std::isnan(comparison.max_abs_error)) comparison.problem = "NaN";
    }
    comparisons.push_back(std::move(comparison));
  }
  return comparisons;
}

}  // namespace hivt::model

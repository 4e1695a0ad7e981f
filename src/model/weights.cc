#include "model/weights.h"

#include <cmath>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <ATen/ATen.h>
#include <ATen/CPUGeneratorImpl.h>
#include <absl/strings/match.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_join.h>
#include <c10/util/Exception.h>
#include <torch/nn/modules/embedding.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>

#include "model/hivt.h"

namespace hivt::model {
namespace {

std::string ShapeString(const at::Tensor& tensor) {
  return absl::StrCat("[", absl::StrJoin(tensor.sizes(), ", "), "]");
}

// Learned tokens and categorical tables: N(0, 0.02^2) in the reference.
bool IsToken(const std::string& name) {
  static constexpr const char* kTokens[] = {"bos_token",
                                            "padding_token",
                                            "cls_token",
                                            "pos_embed",
                                            "is_intersection_embed",
                                            "turn_direction_embed",
                                            "traffic_control_embed"};
  const std::string leaf = name.substr(name.rfind('.') + 1);
  for (const char* token : kTokens) {
    if (leaf == token) return true;
  }
  return false;
}

}  // namespace

absl::Status ApplyStateDict(const TensorDict& state_dict, torch::nn::Module& module) {
  std::map<std::string, at::Tensor> expected;
  for (const auto& item : module.named_parameters(/*recurse=*/true)) {
    expected.emplace(item.key(), item.value());
  }
  for (const auto& item : module.named_buffers(/*recurse=*/true)) {
    expected.emplace(item.key(), item.value());
  }
  std::vector<std::string> problems;
  std::set<std::string> seen;
  for (const auto& [name, tensor] : state_dict) {
    if (!seen.insert(name).second) {
      problems.push_back(absl::StrCat(name, ": duplicated"));
      continue;
    }
    const auto it = expected.find(name);
    if (it == expected.end()) {
      problems.push_back(absl::StrCat(name, ": unexpected"));
    } else if (!tensor.defined() || !tensor.is_floating_point()) {
      problems.push_back(absl::StrCat(name, ": not a floating-point tensor"));
    } else if (tensor.sizes() != it->second.sizes()) {
      problems.push_back(absl::StrCat(name, ": shape ", ShapeString(tensor), " in the file, ",
                                      ShapeString(it->second), " in the model"));
    }
  }
  for (const auto& [name, tensor] : expected) {
    if (seen.count(name) == 0) {
      problems.push_back(absl::StrCat(name, ": missing (model shape ", ShapeString(tensor), ")"));
    }
  }
  if (!problems.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("state_dict: ", problems.size(),
                                                   " problem(s): ", absl::StrJoin(problems, "; ")));
  }
  try {
    at::NoGradGuard no_grad;
    for (const auto& [name, tensor] : state_dict) expected.at(name).copy_(tensor);
  } catch (const c10::Error& e) {
    return absl::InternalError(
        absl::StrCat("state_dict: copy failed: ", e.what_without_backtrace()));
  }
  return absl::OkStatus();
}

absl::StatusOr<TensorDict> InitialStateDict(const HivtOptions& options, uint64_t seed) {
  if (absl::Status status = options.Validate(); !status.ok()) return status;
  try {
    at::NoGradGuard no_grad;
    HiVT model(options);
    at::Generator generator = at::make_generator<at::CPUGeneratorImpl>(seed);
    for (const auto& item : model->named_modules()) {
      if (auto* linear = item.value()->as<torch::nn::Linear>()) {
        const double bound =
            std::sqrt(6.0 / static_cast<double>(linear->weight.size(0) + linear->weight.size(1)));
        linear->weight.uniform_(-bound, bound, generator);
        linear->bias.zero_();
      } else if (auto* norm = item.value()->as<torch::nn::LayerNorm>()) {
        norm->weight.fill_(1.0);
        norm->bias.zero_();
      } else if (auto* embedding = item.value()->as<torch::nn::Embedding>()) {
        embedding->weight.normal_(0.0, 0.02, generator);
      }
    }
    for (const auto& item : model->named_parameters()) {
      const std::string& name = item.key();
      if (IsToken(name)) {
        item.value().normal_(0.0, 0.02, generator);
      } else if (absl::EndsWith(name, "in_proj_weight")) {
        const double bound = std::sqrt(6.0 / static_cast<double>(2 * options.embed_dim));
        item.value().uniform_(-bound, bound, generator);
      } else if (absl::EndsWith(name, "in_proj_bias")) {
        item.value().zero_();
      }
    }
    TensorDict dict;
    for (const auto& item : model->named_parameters()) {
      dict.emplace_back(item.key(), item.value().detach().clone());
    }
    for (const auto& item : model->named_buffers()) {
      dict.emplace_back(item.key(), item.value().detach().clone());
    }
    return dict;
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("initial state_dict: ", e.what_without_backtrace()));
  }
}

}  // namespace hivt::model

// Parity with the official PyTorch model: reading a reference fixture directory (config.json,
// weights.pt, input.pt, output.pt) and comparing our outputs with its output.pt.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <absl/status/statusor.h>

#include "model/hivt_input.h"
#include "model/hivt_options.h"
#include "model/hivt_output.h"
#include "model/tensor_dict.h"

namespace hivt::model {

struct ParityCase {
  HivtOptions options;                 // from config.json "model"
  HivtInput input;                     // input.pt
  TensorDict expected;                 // output.pt: y_hat, pi and intermediates
  std::filesystem::path weights_path;  // weights.pt
};

// config.json's "model" object (official hyper-parameter names, plus our map_radius,
// class_input, num_classes) as HivtOptions. Unknown keys are an error (dropout is read but
// inactive in eval). map_radius defaults to local_radius, as in the official model.
absl::StatusOr<HivtOptions> OptionsFromFixtureConfig(const std::filesystem::path& config_path);

// input.pt's entries (official TemporalData names) as HivtInput.
absl::StatusOr<HivtInput> InputFromTensorDict(const TensorDict& dict);

// Reads the whole case directory (everything but the weights, which HivtModel::Create loads).
absl::StatusOr<ParityCase> LoadParityCase(const std::filesystem::path& dir);

struct TensorComparison {
  std::string name;
  double max_abs_error = 0;
  double max_rel_error = 0;  // max |ours - reference| / (|reference| + atol)
  std::string problem;       // set when we did not produce it or its shape or dtype differ
  bool Passes(double atol) const { return problem.empty() && max_abs_error <= atol; }
};

// One comparison per entry of `expected`, in its order. Integer tensors (edge lists) compare
// exactly, in the reference's order.
std::vector<TensorComparison> CompareWithReference(const HivtOutput& output,
                                                   const TensorDict& expected, double atol);

}  // namespace hivt::model

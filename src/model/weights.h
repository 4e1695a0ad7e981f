// Official-format state_dict handling: strict all-or-nothing loading and fresh initial weights.
#pragma once

#include <cstdint>

#include <absl/status/status.h>
#include <absl/status/statusor.h>
#include <torch/nn/module.h>

#include "model/hivt_options.h"
#include "model/tensor_dict.h"

namespace hivt::model {

// Copies `state_dict` into the parameters and buffers of `module` by name. Nothing is copied
// unless every name matches: INVALID_ARGUMENT lists each missing, unexpected, duplicated or
// mis-shaped entry (with both shapes) and each non-floating tensor.
absl::Status ApplyStateDict(const TensorDict& state_dict, torch::nn::Module& module);

// The state_dict of a freshly initialised model in the official layout (the official init:
// Xavier-uniform Linear weights, zero biases, unit LayerNorms, N(0, 0.02^2) tokens and tables),
// seeded. For tests and benchmarks; serving loads trained weights.
absl::StatusOr<TensorDict> InitialStateDict(const HivtOptions& options, uint64_t seed);

}  // namespace hivt::model

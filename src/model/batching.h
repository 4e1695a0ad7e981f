// Scene-graph batching: several scenes as one graph, as PyTorch Geometric batches HiVT's
// TemporalData (node and lane tensors concatenated, indices offset, no padding).
#pragma once

#include <vector>

#include <absl/status/statusor.h>

#include "model/hivt_input.h"

namespace hivt::model {

// Concatenates `scenes` (each one scene, or itself a batch with `ptr`): agent tensors along
// dim 0, edge_index offset by the agents before it, lane_actor_index rows offset by the lanes and
// agents before it. `ptr` of the result holds the agent offsets of every scene.
absl::StatusOr<HivtInput> BatchInputs(const std::vector<HivtInput>& scenes);

}  // namespace hivt::model

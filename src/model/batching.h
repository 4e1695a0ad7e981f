// Scene-graph batching: several scenes as one graph, as PyTorch Geometric batches HiVT's
// TemporalData (node and lane tensors concatenated, indices offset, no padding), and back.
#pragma once

#include <vector>

#include <ATen/core/Tensor.h>
#include <absl/status/statusor.h>

#include "model/hivt_input.h"
#include "model/hivt_output.h"

namespace hivt::model {

// Concatenates `scenes` (each one scene, or itself a batch with `ptr`): agent tensors along
// dim 0, edge_index offset by the agents before it, lane_actor_index rows offset by the lanes and
// agents before it. `ptr` of the result holds the agent offsets of every scene.
absl::StatusOr<HivtInput> BatchInputs(const std::vector<HivtInput>& scenes);

// Scenes [first_scene, end_scene) of a batched input (`ptr` defined) as a batch of their own:
// their agents, the agent pairs and lane pairs of those agents with agent indices renumbered
// from 0, every lane tensor whole (lanes are only read through lane_actor_index). Its forward
// gives those scenes' rows of the whole batch's forward.
HivtInput SliceScenes(const HivtInput& batch, int64_t first_scene, int64_t end_scene);

// y_hat and pi of each scene of a batched forward, split along the agent dimension by `ptr`
// [B+1]. Intermediates are not split.
std::vector<HivtOutput> SplitOutput(const HivtOutput& output, const at::Tensor& ptr);

}  // namespace hivt::model

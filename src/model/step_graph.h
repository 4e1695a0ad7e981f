// The agent-agent graph of the local encoder: which agents attend to which at each history step
// (within local_radius, both observed). Public so that tools show exactly the edges the model
// uses instead of recomputing them.
#pragma once

#include <cstdint>
#include <vector>

#include <ATen/core/Tensor.h>

#include "model/hivt_input.h"

namespace hivt::model {

// The agent-agent edges of all history steps in one graph. Node t*N + i is agent i at step t;
// edges are ordered by step, then as in edge_index (the official per-step order).
struct StepGraph {
  at::Tensor edge_index;           // [2, E'] int64 agent indices (source j, target i)
  at::Tensor source;               // [E'] int64 node t*N + j
  at::Tensor target;               // [E'] int64 node t*N + i
  at::Tensor edge_attr;            // [E', 2] positions[j, t] - positions[i, t], scene frame
  std::vector<int64_t> step_ends;  // cumulative edge count after each step, [T]
};

// Every agent pair at every history step, kept when both agents are observed at that step and
// strictly closer than `radius` (the official subgraph + DistanceDropEdge per step).
StepGraph BuildStepGraph(const HivtInput& input, int64_t steps, double radius);

}  // namespace hivt::model

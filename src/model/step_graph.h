// The agent-agent graph of the local encoder: which agents attend to which at each history step
// (within local_radius, both observed). Public so that tools show exactly the edges the model
// uses instead of recomputing them.
#pragma once

#include <cstdint>
#include <vector>

#include <ATen/core/Tensor.h>

#include "model/hivt_input.h"

namespace hivt::model {

// Agents [first, end) of a batch: the targets one local-encoder pass computes.
struct AgentRange {
  int64_t first = 0;
  int64_t end = 0;
  int64_t size() const { return end - first; }
};

// Which columns of an index [2, E] (agent pairs, or lane-agent pairs) have their row-1 agent in
// `range`: bool [E].
at::Tensor TargetsIn(const at::Tensor& index, const AgentRange& range);

// The agent-agent edges into the agents of a range, all history steps in one graph. Target node
// t*n + (i - first) is agent i at step t (n agents in the range); source node t*N + j indexes
// all N agents, whose raw inputs are the messages. Edges are ordered by step, then as in
// edge_index (the official per-step order).
struct StepGraph {
  at::Tensor edge_index;           // [2, E'] int64 agent indices of the batch (source j, target i)
  at::Tensor source;               // [E'] int64 node t*N + j
  at::Tensor target;               // [E'] int64 node t*n + (i - first)
  at::Tensor target_agent;         // [E'] int64 i - first
  at::Tensor edge_attr;            // [E', 2] positions[j, t] - positions[i, t], scene frame
  std::vector<int64_t> step_ends;  // cumulative edge count after each step, [T]
};

// Every pair into a target of `targets` at every history step, kept when both agents are
// observed at that step and strictly closer than `radius` (the official subgraph +
// DistanceDropEdge per step).
StepGraph BuildStepGraph(const HivtInput& input, int64_t steps, double radius,
                         const AgentRange& targets);

}  // namespace hivt::model

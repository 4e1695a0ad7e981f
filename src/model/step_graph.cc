#include "model/step_graph.h"

#include <ATen/ATen.h>

namespace hivt::model {

at::Tensor TargetsIn(const at::Tensor& index, const AgentRange& range) {
  const at::Tensor agent = index.select(0, 1);
  return at::logical_and(agent.ge(range.first), agent.lt(range.end));
}

StepGraph BuildStepGraph(const HivtInput& input, int64_t steps, double radius,
                         const AgentRange& targets) {
  const int64_t num_nodes = input.x.size(0);
  at::Tensor pairs = input.edge_index;
  if (targets.first != 0 || targets.end != num_nodes) {
    pairs = pairs.index_select(1, TargetsIn(pairs, targets).nonzero().squeeze(1));
  }
  const int64_t num_pairs = pairs.size(1);
  StepGraph graph;
  const at::TensorOptions index_options = pairs.options();
  if (num_pairs == 0) {
    graph.edge_index = at::empty({2, 0}, index_options);
    graph.source = at::empty({0}, index_options);
    graph.target = at::empty({0}, index_options);
    graph.target_agent = at::empty({0}, index_options);
    graph.edge_attr = at::empty({0, 2}, input.positions.options());
    graph.step_ends.assign(steps, 0);
    return graph;
  }
  const at::Tensor source = pairs.select(0, 0);
  const at::Tensor target = pairs.select(0, 1);
  const at::Tensor positions = input.positions.narrow(1, 0, steps);
  const at::Tensor valid = input.padding_mask.narrow(1, 0, steps).logical_not();
  // [T, E, 2], time-major so that the kept (step, pair) entries come out in the official order.
  const at::Tensor offsets =
      at::sub(positions.index_select(0, source), positions.index_select(0, target))
          .transpose(0, 1)
          .contiguous();
  const at::Tensor both_valid =
      at::logical_and(valid.index_select(0, source), valid.index_select(0, target)).t();
  const at::Tensor keep =
      at::logical_and(both_valid, at::linalg_vector_norm(offsets, 2, {-1}).lt(radius));
  const at::Tensor kept = keep.reshape({-1}).nonzero().squeeze(1);  // t * E + e, ascending
  const at::Tensor step = at::div(kept, num_pairs, "trunc");
  const at::Tensor pair = kept - step * num_pairs;
  graph.edge_index = pairs.index_select(1, pair);
  graph.source = step * num_nodes + graph.edge_index.select(0, 0);
  graph.target_agent = graph.edge_index.select(0, 1) - targets.first;
  graph.target = step * targets.size() + graph.target_agent;
  graph.edge_attr = offsets.view({steps * num_pairs, 2}).index_select(0, kept);
  const at::Tensor ends = keep.sum(1).cumsum(0).cpu();
  const int64_t* data = ends.data_ptr<int64_t>();
  graph.step_ends.assign(data, data + steps);
  return graph;
}

}  // namespace hivt::model

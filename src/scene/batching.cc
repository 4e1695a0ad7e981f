#include "scene/batching.h"

#include <utility>

#include <ATen/ATen.h>

#include "model/batching.h"

namespace hivt::scene {
namespace {

at::Tensor Int64Vector(const std::vector<int64_t>& values) {
  at::Tensor tensor =
      at::empty({static_cast<int64_t>(values.size())}, at::TensorOptions().dtype(at::kLong));
  std::copy(values.begin(), values.end(), tensor.data_ptr<int64_t>());
  return tensor;
}

}  // namespace

absl::StatusOr<SceneBatch> CollateScenes(absl::Span<const EncodedScene> scenes) {
  std::vector<model::HivtInput> inputs;
  std::vector<at::Tensor> batch, predict, category, lane_positions, origin, theta;
  std::vector<int64_t> lane_ptr = {0}, edge_ptr = {0}, pair_ptr = {0};
  std::vector<int64_t> agent_index, av_index;
  SceneBatch out;
  int64_t node_offset = 0;
  for (size_t b = 0; b < scenes.size(); ++b) {
    const EncodedScene& scene = scenes[b];
    inputs.push_back(scene.input);
    batch.push_back(
        at::full({scene.num_nodes}, static_cast<int64_t>(b), at::TensorOptions().dtype(at::kLong)));
    predict.push_back(scene.predict_mask);
    category.push_back(scene.agent_category);
    lane_positions.push_back(scene.lane_positions);
    origin.push_back(scene.origin);
    theta.push_back(scene.theta.reshape({1}));
    agent_index.push_back(scene.agent_index + node_offset);
    av_index.push_back(scene.av_index < 0 ? -1 : scene.av_index + node_offset);
    lane_ptr.push_back(lane_ptr.back() + scene.input.lane_vectors.size(0));
    edge_ptr.push_back(edge_ptr.back() + scene.input.edge_index.size(1));
    pair_ptr.push_back(pair_ptr.back() + scene.input.lane_actor_index.size(1));
    node_offset += scene.num_nodes;
    out.scenes.push_back(scene.meta);
  }
  // The model's own concatenation for its inputs, so that both sides batch alike.
  absl::StatusOr<model::HivtInput> input = model::BatchInputs(inputs);
  if (!input.ok()) return input.status();
  out.input = *std::move(input);
  out.batch = at::cat(batch);
  out.lane_ptr = Int64Vector(lane_ptr);
  out.edge_ptr = Int64Vector(edge_ptr);
  out.lane_actor_ptr = Int64Vector(pair_ptr);
  out.agent_index = Int64Vector(agent_index);
  out.av_index = Int64Vector(av_index);
  out.predict_mask = at::cat(predict);
  out.agent_category = at::cat(category);
  out.lane_positions = at::cat(lane_positions);
  out.origin = at::cat(origin);
  out.theta = at::cat(theta);
  return out;
}

}  // namespace hivt::scene

// Scenes for the model tests: the smallest scene the model accepts, a reference fixture's batch
// cut into its scenes, and a guard for libtorch's process-wide thread count.
#pragma once

#include <cstdint>
#include <filesystem>
#include <utility>
#include <vector>

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <absl/status/statusor.h>
#include <absl/strings/str_cat.h>

#include "model/hivt_input.h"
#include "model/hivt_options.h"
#include "model/parity.h"
#include "model/tensor_dict.h"

namespace hivt::model::testing {

// One agent and no lanes.
inline HivtInput LoneAgentScene(const HivtOptions& options) {
  const int64_t steps = options.historical_steps;
  HivtInput scene;
  scene.x = at::full({1, steps, 2}, 0.5f);
  scene.x.select(1, 0).zero_();
  scene.positions = at::zeros({1, steps + options.future_steps, 2});
  scene.positions.narrow(1, 0, steps).copy_(at::cumsum(scene.x, 1));
  scene.edge_index = at::empty({2, 0}, at::kLong);
  scene.padding_mask = at::zeros({1, steps + options.future_steps}, at::kBool);
  scene.bos_mask = at::zeros({1, steps}, at::kBool);
  scene.bos_mask[0][0] = true;
  scene.rotate_angles = at::full({1}, 0.785f);
  scene.lane_vectors = at::empty({0, 2});
  scene.is_intersections = at::empty({0}, at::kByte);
  scene.turn_directions = at::empty({0}, at::kByte);
  scene.traffic_controls = at::empty({0}, at::kByte);
  scene.lane_actor_index = at::empty({2, 0}, at::kLong);
  scene.lane_actor_vectors = at::empty({0, 2});
  return scene;
}

// The scenes of fixture case `dir`, whose input.pt is a PyTorch Geometric batch with the offsets
// ptr, lane_ptr, edge_ptr and lane_actor_ptr: each scene alone, as preprocessing makes one
// (indices counted from its own first agent and lane, no ptr).
inline absl::StatusOr<std::vector<HivtInput>> FixtureScenes(const std::filesystem::path& dir) {
  absl::StatusOr<TensorDict> dict = LoadTensorDict(dir / "input.pt");
  if (!dict.ok()) return dict.status();
  absl::StatusOr<HivtInput> batch = InputFromTensorDict(*dict);
  if (!batch.ok()) return batch.status();
  for (const char* name : {"ptr", "lane_ptr", "edge_ptr", "lane_actor_ptr"}) {
    if (FindTensor(*dict, name) == nullptr) {
      return absl::NotFoundError(absl::StrCat(dir.string(), "/input.pt: no ", name));
    }
  }
  std::vector<HivtInput> scenes;
  for (int64_t s = 0; s + 1 < FindTensor(*dict, "ptr")->size(0); ++s) {
    const auto range = [&](const char* name) {
      const at::Tensor& offsets = *FindTensor(*dict, name);
      const int64_t begin = offsets[s].item<int64_t>();
      return std::make_pair(begin, offsets[s + 1].item<int64_t>() - begin);
    };
    const auto [first_agent, agents] = range("ptr");
    const auto [first_lane, lanes] = range("lane_ptr");
    const auto [first_edge, edges] = range("edge_ptr");
    const auto [first_pair, pairs] = range("lane_actor_ptr");
    const auto rows = [](const at::Tensor& tensor, int64_t first, int64_t count) {
      return tensor.defined() ? tensor.narrow(0, first, count) : tensor;
    };
    HivtInput scene;
    scene.x = rows(batch->x, first_agent, agents);
    scene.positions = rows(batch->positions, first_agent, agents);
    scene.padding_mask = rows(batch->padding_mask, first_agent, agents);
    scene.bos_mask = rows(batch->bos_mask, first_agent, agents);
    scene.rotate_angles = rows(batch->rotate_angles, first_agent, agents);
    scene.agent_type = rows(batch->agent_type, first_agent, agents);
    scene.y = rows(batch->y, first_agent, agents);
    scene.lane_vectors = rows(batch->lane_vectors, first_lane, lanes);
    scene.is_intersections = rows(batch->is_intersections, first_lane, lanes);
    scene.turn_directions = rows(batch->turn_directions, first_lane, lanes);
    scene.traffic_controls = rows(batch->traffic_controls, first_lane, lanes);
    scene.edge_index = batch->edge_index.narrow(1, first_edge, edges) - first_agent;
    scene.lane_actor_index = batch->lane_actor_index.narrow(1, first_pair, pairs) -
                             at::tensor({first_lane, first_agent}, at::kLong).view({2, 1});
    scene.lane_actor_vectors = rows(batch->lane_actor_vectors, first_pair, pairs);
    scenes.push_back(std::move(scene));
  }
  return scenes;
}

// Restores libtorch's process-wide intra-op thread count when a test changes it.
class ThreadCountRestorer {
 public:
  ThreadCountRestorer() : threads_(at::get_num_threads()) {}
  ~ThreadCountRestorer() { at::set_num_threads(threads_); }
  ThreadCountRestorer(const ThreadCountRestorer&) = delete;
  ThreadCountRestorer& operator=(const ThreadCountRestorer&) = delete;

 private:
  int threads_;
};

}  // namespace hivt::model::testing

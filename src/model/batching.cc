#include "model/batching.h"

#include <cstdint>
#include <functional>

#include <ATen/ATen.h>
#include <absl/strings/str_cat.h>
#include <c10/util/Exception.h>

namespace hivt::model {
namespace {

// Concatenates field `get` of every scene along `dim`; undefined if any scene lacks it.
at::Tensor Concat(const std::vector<HivtInput>& scenes,
                  const std::function<const at::Tensor&(const HivtInput&)>& get, int64_t dim) {
  std::vector<at::Tensor> parts;
  for (const HivtInput& scene : scenes) {
    if (!get(scene).defined()) return at::Tensor();
    parts.push_back(get(scene));
  }
  return at::cat(parts, dim);
}

}  // namespace

absl::StatusOr<HivtInput> BatchInputs(const std::vector<HivtInput>& scenes) {
  if (scenes.empty()) return absl::InvalidArgumentError("scenes: empty batch");
  try {
    // Not InferenceMode: a training step saves these inputs for its backward, which inference
    // tensors cannot be.
    at::NoGradGuard no_grad;
    HivtInput batch;
    std::vector<at::Tensor> edge_index, lane_actor_index, ptr{at::zeros({1}, at::kLong)};
    int64_t agents = 0;
    int64_t lanes = 0;
    for (size_t s = 0; s < scenes.size(); ++s) {
      const HivtInput& scene = scenes[s];
      if (!scene.x.defined() || !scene.edge_index.defined() || !scene.lane_vectors.defined() ||
          !scene.lane_actor_index.defined()) {
        return absl::InvalidArgumentError(absl::StrCat(
            "scenes[", s, "]: x, edge_index, lane_vectors and lane_actor_index are required"));
      }
      edge_index.push_back(scene.edge_index + agents);
      lane_actor_index.push_back(scene.lane_actor_index +
                                 at::tensor({lanes, agents}, at::kLong).view({2, 1}));
      const at::Tensor scene_ptr =
          scene.ptr.defined() ? scene.ptr : at::tensor({int64_t{0}, scene.x.size(0)}, at::kLong);
      ptr.push_back(scene_ptr.narrow(0, 1, scene_ptr.size(0) - 1) + agents);
      agents += scene.x.size(0);
      lanes += scene.lane_vectors.size(0);
    }
    batch.x = Concat(scenes, &HivtInput::x, 0);
    batch.positions = Concat(scenes, &HivtInput::positions, 0);
    batch.edge_index = at::cat(edge_index, 1);
    batch.padding_mask = Concat(scenes, &HivtInput::padding_mask, 0);
    batch.bos_mask = Concat(scenes, &HivtInput::bos_mask, 0);
    batch.rotate_angles = Concat(scenes, &HivtInput::rotate_angles, 0);
    batch.lane_vectors = Concat(scenes, &HivtInput::lane_vectors, 0);
    batch.is_intersections = Concat(scenes, &HivtInput::is_intersections, 0);
    batch.turn_directions = Concat(scenes, &HivtInput::turn_directions, 0);
    batch.traffic_controls = Concat(scenes, &HivtInput::traffic_controls, 0);
    batch.lane_actor_index = at::cat(lane_actor_index, 1);
    batch.lane_actor_vectors = Concat(scenes, &HivtInput::lane_actor_vectors, 0);
    batch.agent_type = Concat(scenes, &HivtInput::agent_type, 0);
    batch.ptr = at::cat(ptr);
    batch.y = Concat(scenes, &HivtInput::y, 0);
    return batch;
  } catch (const c10::Error& e) {
    return absl::InvalidArgumentError(
        absl::StrCat("scenes: cannot be batched: ", e.what_without_backtrace()));
  }
}

}  // namespace hivt::model

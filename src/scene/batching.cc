#include "scene/batching.h"

#include <utility>

#include "model/batching.h"

namespace hivt::scene {

absl::StatusOr<SceneBatch> CollateScenes(absl::Span<const EncodedScene> scenes) {
  std::vector<model::HivtInput> inputs;
  inputs.reserve(scenes.size());
  SceneBatch out;
  for (const EncodedScene& scene : scenes) {
    inputs.push_back(scene.input);
    out.scenes.push_back(scene.meta);
  }
  absl::StatusOr<model::HivtInput> input = model::BatchInputs(inputs);
  if (!input.ok()) return input.status();
  out.input = *std::move(input);
  return out;
}

}  // namespace hivt::scene

// Batching (docs/spec/preprocessing.md 9) for training: several EncodedScenes -> one HivtInput
// graph, concatenated the way PyTorch Geometric does it, with each scene's metadata for decoding.
// Serving does not batch here: HivtModel::ForwardScenes takes the scenes themselves.
#pragma once

#include <vector>

#include <absl/status/statusor.h>
#include <absl/types/span.h>

#include "model/hivt_input.h"
#include "scene/preprocess.h"

namespace hivt::scene {

// The model input of B scenes and what decoding needs of each.
struct SceneBatch {
  model::HivtInput input;  // official names; input.ptr holds the node offsets
  std::vector<SceneMeta> scenes;
};

// Concatenates `scenes` in order. No padding: each scene's outputs equal those of running it alone
// up to float summation order, since no edge crosses scenes. INVALID_ARGUMENT for no scenes.
absl::StatusOr<SceneBatch> CollateScenes(absl::Span<const EncodedScene> scenes);

}  // namespace hivt::scene

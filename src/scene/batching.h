// Batching (preprocessing.md 9): several EncodedScenes -> one HivtInput graph, concatenated the way
// PyTorch Geometric does it, plus the per-scene pointers and metadata decoding needs.
#pragma once

#include <vector>

#include <ATen/core/Tensor.h>
#include <absl/status/statusor.h>
#include <absl/types/span.h>

#include "model/hivt_input.h"
#include "scene/preprocess.h"

namespace hivt::scene {

// The model input of B scenes and what the model does not read but decoding and evaluation do.
struct SceneBatch {
  model::HivtInput input;     // official names; input.ptr holds the node offsets
  at::Tensor batch;           // [N_total] int64: scene of each node
  at::Tensor lane_ptr;        // [B+1] int64: lane segment offsets
  at::Tensor edge_ptr;        // [B+1] int64: agent-agent edge offsets
  at::Tensor lane_actor_ptr;  // [B+1] int64: lane-actor pair offsets
  at::Tensor agent_index;     // [B] int64: reference node of each scene, batch numbering
  at::Tensor av_index;        // [B] int64: ego node in batch numbering, -1 stays -1
  at::Tensor predict_mask;    // [N_total] bool
  at::Tensor agent_category;  // [N_total] int64
  at::Tensor lane_positions;  // [L_total, 2] float32
  at::Tensor origin;          // [B, 2] float64
  at::Tensor theta;           // [B] float64
  std::vector<SceneMeta> scenes;
};

// Concatenates `scenes` in order. No padding: each scene's outputs equal those of running it alone
// up to float summation order, since no edge crosses scenes. INVALID_ARGUMENT for no scenes.
absl::StatusOr<SceneBatch> CollateScenes(absl::Span<const EncodedScene> scenes);

}  // namespace hivt::scene

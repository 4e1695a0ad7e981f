// Decoding (docs/spec/preprocessing.md 10): HiVT's agent-frame output -> ranked city-frame
// forecasts.
#pragma once

#include <ATen/core/Tensor.h>
#include <absl/status/statusor.h>

#include "scene/preprocess.h"
#include "scene/scene_input.h"

namespace hivt::scene {

// One scene's model output (HivtModel::ForwardScenes, which fails a scene whose output is not
// finite): `y_hat` [F, N, H, 4] (location x, y and Laplace scale x, y in each node's agent frame,
// relative to its position now) and `pi` [N, F] mode logits, any float dtype and device.
// Forecasts the selected nodes (SceneNode::selected) with the scene's num_modes
// most probable modes (renormalised) over its horizon_steps; every other node and each dropped
// agent goes to not_forecast_track_ids. Forecasts are in the request's agent order
// (SceneNode::input_index), as constant velocity answers. INTERNAL when the shapes do not fit the
// scene (a model / preprocessing mismatch).
absl::StatusOr<SceneForecast> DecodeScene(const SceneMeta& meta, const at::Tensor& y_hat,
                                          const at::Tensor& pi);

}  // namespace hivt::scene

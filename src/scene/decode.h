// Decoding (preprocessing.md 10): HiVT's agent-frame output -> ranked city-frame forecasts.
#pragma once

#include <vector>

#include <ATen/core/Tensor.h>
#include <absl/status/statusor.h>

#include "scene/batching.h"
#include "scene/preprocess.h"
#include "scene/scene_input.h"

namespace hivt::scene {

// One scene's slice of the model output: `y_hat` [F, N, H, 4] (location x, y and Laplace scale x,
// y in each node's agent frame, relative to its position now) and `pi` [N, F] mode logits, any
// float dtype and device. Forecasts the nodes with predict_mask that the scene's selection asks
// for, with its num_modes most probable modes (renormalised) over its horizon_steps; every other
// node and each dropped agent goes to not_forecast_track_ids. Forecasts are in the request's agent
// order (SceneNode::input_index), as constant velocity answers. INTERNAL when the shapes do not fit
// the scene (a model / preprocessing mismatch) or the slice holds a non-finite value.
absl::StatusOr<SceneForecast> DecodeScene(const SceneMeta& meta, const at::Tensor& y_hat,
                                          const at::Tensor& pi);

// DecodeScene for every scene of `batch`, given the batch's y_hat [F, N_total, H, 4] and
// pi [N_total, F], one result per scene: scenes share no edge (spec 9), so one scene's failure
// (a non-finite output) says nothing of the others. INTERNAL when the batch's shapes do not fit.
absl::StatusOr<std::vector<absl::StatusOr<SceneForecast>>> DecodeEachScene(const SceneBatch& batch,
                                                                           const at::Tensor& y_hat,
                                                                           const at::Tensor& pi);

// DecodeEachScene, failing with the first scene that fails.
absl::StatusOr<std::vector<SceneForecast>> DecodeBatch(const SceneBatch& batch,
                                                       const at::Tensor& y_hat,
                                                       const at::Tensor& pi);

}  // namespace hivt::scene

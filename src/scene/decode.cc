#include "scene/decode.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>
#include <utility>

#include <ATen/ATen.h>
#include <absl/strings/str_cat.h>

#include "common/error_reason.h"
#include "model/tensor_dict.h"
#include "scene/rules.h"

namespace hivt::scene {
namespace {

absl::Status Mismatch(absl::string_view what) {
  return MakeError(absl::StatusCode::kInternal, ErrorReason::kInternal,
                   absl::StrCat("decode: ", what));
}

}  // namespace

absl::StatusOr<SceneForecast> DecodeScene(const SceneMeta& meta, const at::Tensor& y_hat,
                                          const at::Tensor& pi) {
  const int64_t n = static_cast<int64_t>(meta.nodes.size());
  if (y_hat.dim() != 4 || y_hat.size(1) != n || y_hat.size(3) != 4) {
    return Mismatch(absl::StrCat("y_hat of shape ", model::Shape(y_hat), " for ", n,
                                 " nodes; expected [F, N, H, 4]"));
  }
  const int64_t num_model_modes = y_hat.size(0);
  const int64_t model_horizon = y_hat.size(2);
  if (pi.dim() != 2 || pi.size(0) != n || pi.size(1) != num_model_modes) {
    return Mismatch(absl::StrCat("pi of shape ", model::Shape(pi), "; expected [", n, ", ",
                                 num_model_modes, "]"));
  }
  if (meta.num_modes < 1 || meta.num_modes > num_model_modes) {
    return Mismatch(absl::StrCat("scene asks for ", meta.num_modes, " modes; the model gives ",
                                 num_model_modes));
  }
  if (meta.horizon_steps < 1 || meta.horizon_steps > model_horizon) {
    return Mismatch(absl::StrCat("scene asks for ", meta.horizon_steps, " steps; the model gives ",
                                 model_horizon));
  }
  const at::Tensor locs = y_hat.to(at::kCPU, at::kDouble).contiguous();
  const at::Tensor logits = pi.to(at::kCPU, at::kDouble).contiguous();
  const double* loc = locs.data_ptr<double>();
  const double* logit = logits.data_ptr<double>();

  // Forecasts follow the request's agent order (node 0, the reference agent, may be any of them).
  std::vector<int64_t> request_order(n);
  std::iota(request_order.begin(), request_order.end(), 0);
  std::stable_sort(request_order.begin(), request_order.end(), [&](int64_t a, int64_t b) {
    return meta.nodes[a].input_index < meta.nodes[b].input_index;
  });
  SceneForecast forecast;
  forecast.scene_id = meta.scene_id;
  std::vector<int> ranked(num_model_modes);
  std::vector<double> prob(num_model_modes);
  for (const int64_t i : request_order) {
    const SceneNode& node = meta.nodes[i];
    if (!node.selected) {
      forecast.not_forecast_track_ids.push_back(node.track_id);
      continue;
    }
    // 10.3: softmax after subtracting the maximum.
    const double* node_logits = logit + i * num_model_modes;
    const double max_logit = *std::max_element(node_logits, node_logits + num_model_modes);
    double sum = 0.0;
    for (int64_t f = 0; f < num_model_modes; ++f) {
      prob[f] = std::exp(node_logits[f] - max_logit);
      sum += prob[f];
    }
    for (double& p : prob) p /= sum;
    // 10.4: most probable first; a stable sort keeps the lower mode first on ties.
    std::iota(ranked.begin(), ranked.end(), 0);
    std::stable_sort(ranked.begin(), ranked.end(), [&](int a, int b) { return prob[a] > prob[b]; });
    double kept = 0.0;
    for (int r = 0; r < meta.num_modes; ++r) kept += prob[ranked[r]];

    // 10.1-10.2: P = p_i[49] + R(psi_i) loc, with psi_i from the float64 preprocessing values.
    const double c = std::cos(node.heading_city_rad);
    const double s = std::sin(node.heading_city_rad);
    AgentForecast agent;
    agent.track_id = node.track_id;
    agent.heading_rad = node.heading_city_rad;
    agent.modes.resize(meta.num_modes);
    for (int r = 0; r < meta.num_modes; ++r) {
      const int f = ranked[r];
      ForecastMode& mode = agent.modes[r];
      mode.probability = prob[f] / kept;
      mode.points_m.resize(meta.horizon_steps);
      mode.scales_m.resize(meta.horizon_steps);
      const double* step = loc + (f * n + i) * model_horizon * 4;
      for (int k = 0; k < meta.horizon_steps; ++k, step += 4) {
        mode.points_m[k] = {node.x_city_m + c * step[0] - s * step[1],
                            node.y_city_m + s * step[0] + c * step[1]};
        mode.scales_m[k] = {step[2], step[3]};
      }
    }
    forecast.agents.push_back(std::move(agent));
  }
  forecast.not_forecast_track_ids.insert(forecast.not_forecast_track_ids.end(),
                                         meta.dropped_track_ids.begin(),
                                         meta.dropped_track_ids.end());
  return forecast;
}

}  // namespace hivt::scene

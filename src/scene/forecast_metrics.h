// Forecast metrics of docs/spec/preprocessing.md section 12: minADE_k, minFDE_k, miss rate and
// brier-minFDE_k of one agent's ranked modes against its ground truth, and their means.
#pragma once

#include <array>
#include <vector>

#include "scene/scene_input.h"

namespace hivt::scene {

inline constexpr double kMissThresholdM = 2.0;

struct AgentScore {
  int best_rank = 0;  // rank (0 = most probable) of the best-endpoint mode among the top k
  double best_probability = 0.0;  // its probability renormalised over the top k
  double min_ade_m = 0.0;         // ADE of the best-endpoint mode (not the minimum ADE over modes)
  double min_fde_m = 0.0;
  bool miss = false;  // min_fde_m > kMissThresholdM
  double brier_min_fde_m = 0.0;
  std::vector<double> error_by_step_m;  // |P[best, t] - G[t]| per step, for horizon curves
};

// Scores the first k ranked modes of `forecast` against `truth` (city frame, one point per
// step; the forecast must have at least truth.size() points per mode and at least k modes).
// Ties in final displacement keep the better-ranked mode.
AgentScore ScoreAgent(const AgentForecast& forecast,
                      const std::vector<std::array<double, 2>>& truth, int k);

struct MetricSummary {
  int count = 0;
  double min_ade_m = 0.0;
  double min_fde_m = 0.0;
  double miss_rate = 0.0;
  double brier_min_fde_m = 0.0;
};

// Means over agents; thread-compatible.
class MetricAccumulator {
 public:
  void Add(const AgentScore& score);
  MetricSummary Summary() const;

 private:
  int count_ = 0;
  double sum_ade_m_ = 0.0;
  double sum_fde_m_ = 0.0;
  double misses_ = 0.0;
  double sum_brier_m_ = 0.0;
};

}  // namespace hivt::scene

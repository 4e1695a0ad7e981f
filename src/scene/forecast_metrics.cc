#include "scene/forecast_metrics.h"

#include <cmath>

namespace hivt::scene {
namespace {

double Distance(const std::array<double, 2>& a, const std::array<double, 2>& b) {
  return std::hypot(a[0] - b[0], a[1] - b[1]);
}

}  // namespace

AgentScore ScoreAgent(const AgentForecast& forecast,
                      const std::vector<std::array<double, 2>>& truth, int k) {
  const size_t steps = truth.size();
  AgentScore score;
  double top_k_probability = 0.0;
  double best_fde = INFINITY;
  for (int rank = 0; rank < k; ++rank) {
    const ForecastMode& mode = forecast.modes[rank];
    top_k_probability += mode.probability;
    const double fde = Distance(mode.points_m[steps - 1], truth[steps - 1]);
    if (fde < best_fde) {
      best_fde = fde;
      score.best_rank = rank;
    }
  }
  const ForecastMode& best = forecast.modes[score.best_rank];
  score.error_by_step_m.resize(steps);
  double sum_error = 0.0;
  for (size_t t = 0; t < steps; ++t) {
    score.error_by_step_m[t] = Distance(best.points_m[t], truth[t]);
    sum_error += score.error_by_step_m[t];
  }
  score.min_fde_m = best_fde;
  score.min_ade_m = sum_error / static_cast<double>(steps);
  score.miss = best_fde > kMissThresholdM;
  score.best_probability = best.probability / top_k_probability;
  score.brier_min_fde_m =
      best_fde + (1.0 - score.best_probability) * (1.0 - score.best_probability);
  return score;
}

void MetricAccumulator::Add(const AgentScore& score) {
  ++count_;
  sum_ade_m_ += score.min_ade_m;
  sum_fde_m_ += score.min_fde_m;
  misses_ += score.miss ? 1.0 : 0.0;
  sum_brier_m_ += score.brier_min_fde_m;
}

MetricSummary MetricAccumulator::Summary() const {
  MetricSummary summary;
  summary.count = count_;
  if (count_ == 0) return summary;
  const double n = static_cast<double>(count_);
  summary.min_ade_m = sum_ade_m_ / n;
  summary.min_fde_m = sum_fde_m_ / n;
  summary.miss_rate = misses_ / n;
  summary.brier_min_fde_m = sum_brier_m_ / n;
  return summary;
}

}  // namespace hivt::scene

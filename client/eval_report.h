// EvalReport: the forecast metrics of `hivt-client eval` per agent group, AV2 class, k and
// horizon, written as CSV rows; EvalChartSvg draws the rows of several runs (HD, OSM, no map,
// constant velocity) side by side.
#pragma once

#include <array>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include <absl/status/statusor.h>
#include <absl/strings/string_view.h>

#include "scene/forecast_metrics.h"
#include "scene/scene_input.h"

namespace hivt::client {

inline constexpr int kHorizonStepsPerSecond = 10;

struct EvalKey {
  std::string group;        // "all" (every agent with a complete future), "scored", "focal"
  std::string agent_class;  // an AV2 object type name, or "all"
  int k = 6;
  int horizon_steps = 60;
  bool operator<(const EvalKey& other) const {
    return std::tie(group, agent_class, k, horizon_steps) <
           std::tie(other.group, other.agent_class, other.k, other.horizon_steps);
  }
};

class EvalReport {
 public:
  // Scores one forecast agent against its complete future (one point per future step) at
  // horizons 1-6 s and k = 1 and 6, in every group and class it belongs to. Every horizon scores
  // the same mode, the best of the top k at the last step of `truth` (6 s for a complete future,
  // docs/spec/preprocessing.md 12): a horizon's min_fde_m is that mode's error at the horizon, its
  // min_ade_m the mean error up to it, not a new best mode per horizon.
  void Add(const scene::AgentForecast& ranked, const std::vector<std::array<double, 2>>& truth,
           scene::ObjectType type, int object_category);
  scene::MetricSummary Summary(const EvalKey& key) const;

  // Header plus one row per key: label,group,class,k,horizon_s,count,min_ade_m,min_fde_m,
  // miss_rate,brier_min_fde_m.
  std::string Csv(const std::string& label) const;

 private:
  std::map<EvalKey, scene::MetricAccumulator> metrics_;
};

struct EvalRow {
  std::string label;
  EvalKey key;
  scene::MetricSummary summary;
};

// Rows of EvalReport::Csv; INVALID_ARGUMENT naming `name`, the line and the field otherwise.
absl::StatusOr<std::vector<EvalRow>> ParseEvalCsv(absl::string_view text, const std::string& name);

// Two panels: minFDE6 at 6 s per class (all agents with a complete future), and the vehicles'
// error per horizon of their 6 s best of 6 modes; one colour per label, in the order the labels
// first appear.
std::string EvalChartSvg(const std::vector<EvalRow>& rows);

}  // namespace hivt::client

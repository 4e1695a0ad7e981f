#include "serving/constant_velocity_predictor.h"

#include <cmath>
#include <utility>

#include "scene/rules.h"

namespace hivt::serving {
namespace {

constexpr double kStepS = 0.1;
constexpr int kVelocityWindowSteps = 5;

struct FanMode {
  double speed_factor;
  double yaw_rate_rad_per_step;
  double weight;  // unnormalised probability
};
constexpr FanMode kFan[scene::kMaxModes] = {
    {1.0, 0.0, 0.40}, {1.0, 0.01, 0.15}, {1.0, -0.01, 0.15},
    {0.6, 0.0, 0.12}, {1.4, 0.0, 0.12},  {0.0, 0.0, 0.06},
};

struct Motion {
  double x_m, y_m;        // now
  double vx_mps, vy_mps;  // velocity
  double heading_rad;
};

Motion EstimateMotion(const scene::AgentInput& agent) {
  const int now = static_cast<int>(agent.history.size()) - 1;
  const scene::AgentState& current = agent.history[now];
  Motion motion{current.x_m, current.y_m, 0.0, 0.0, current.heading_rad.value_or(0.0)};
  int earliest = -1;
  for (int t = now - 1; t >= 0 && t >= now - kVelocityWindowSteps; --t) {
    if (agent.history[t].valid) earliest = t;
  }
  if (earliest >= 0) {
    const double dt_s = (now - earliest) * kStepS;
    motion.vx_mps = (current.x_m - agent.history[earliest].x_m) / dt_s;
    motion.vy_mps = (current.y_m - agent.history[earliest].y_m) / dt_s;
  } else {
    motion.vx_mps = current.velocity_x_mps.value_or(0.0);
    motion.vy_mps = current.velocity_y_mps.value_or(0.0);
  }
  if (motion.vx_mps != 0.0 || motion.vy_mps != 0.0) {
    motion.heading_rad = std::atan2(motion.vy_mps, motion.vx_mps);
  }
  return motion;
}

scene::AgentForecast ForecastAgent(const scene::AgentInput& agent, int horizon_steps,
                                   int num_modes) {
  const Motion motion = EstimateMotion(agent);
  const double speed_mps = std::hypot(motion.vx_mps, motion.vy_mps);
  scene::AgentForecast forecast;
  forecast.track_id = agent.track_id;
  forecast.heading_rad = motion.heading_rad;
  double total_weight = 0.0;
  for (int r = 0; r < num_modes; ++r) total_weight += kFan[r].weight;
  for (int r = 0; r < num_modes; ++r) {
    scene::ForecastMode mode;
    mode.probability = kFan[r].weight / total_weight;
    double x = motion.x_m;
    double y = motion.y_m;
    double heading = motion.heading_rad;
    const double step_m = speed_mps * kFan[r].speed_factor * kStepS;
    for (int k = 0; k < horizon_steps; ++k) {
      heading += kFan[r].yaw_rate_rad_per_step;
      x += step_m * std::cos(heading);
      y += step_m * std::sin(heading);
      mode.points_m.push_back({x, y});
      mode.scales_m.push_back({0.3 + 0.05 * k, 0.15 + 0.025 * k});
    }
    forecast.modes.push_back(std::move(mode));
  }
  return forecast;
}

// The baseline needs no features: the prepared scene is the input itself.
// The forecast itself: extrapolation costs less than keeping a copy of the scene (whose inline
// map may be megabytes) until the batch runs.
class PreparedForecast final : public PreparedScene {
 public:
  PreparedForecast(scene::SceneForecast answer, int num_agents)
      : forecast(std::move(answer)), agents(num_agents) {}
  SceneCost Cost() const override { return {agents, 0}; }
  scene::SceneForecast forecast;
  int agents = 0;
};

scene::SceneForecast ForecastScene(const scene::SceneInput& input) {
  scene::SceneForecast forecast;
  forecast.scene_id = input.scene_id;
  forecast.map_source_used = scene::MapSource::kNone;
  if (input.map_source == scene::MapSource::kHd || input.map_source == scene::MapSource::kOsm ||
      input.map_source == scene::MapSource::kLanelet2) {
    forecast.fallback = true;
    forecast.fallback_reason = "the constant-velocity predictor uses no map";
  }
  for (const scene::AgentInput& agent : input.agents) {
    if (scene::IsSelected(agent, input.predict)) {
      forecast.agents.push_back(ForecastAgent(agent, input.horizon_steps, input.num_modes));
    } else {
      forecast.not_forecast_track_ids.push_back(agent.track_id);
    }
  }
  return forecast;
}

}  // namespace

ConstantVelocityPredictor::ConstantVelocityPredictor() {
  info_.name = kConstantVelocityName;
  info_.version = "1";
  info_.kind = kConstantVelocityKind;
  info_.device = "cpu";
  info_.trained = false;
  info_.config = {{"velocity_window_steps", std::to_string(kVelocityWindowSteps)},
                  {"modes", "speed x1/x1/x1/x0.6/x1.4/x0, yaw 0/+0.01/-0.01/0/0/0 rad per step"}};
  info_.preprocessing = {{"map", "none"}};
}

absl::StatusOr<std::unique_ptr<PreparedScene>> ConstantVelocityPredictor::Prepare(
    const scene::SceneInput& scene, absl::Time /*deadline*/) {
  return std::make_unique<PreparedForecast>(ForecastScene(scene),
                                            static_cast<int>(scene.agents.size()));
}

absl::StatusOr<std::vector<scene::SceneForecast>> ConstantVelocityPredictor::RunBatch(
    std::vector<std::unique_ptr<PreparedScene>> scenes) {
  std::vector<scene::SceneForecast> forecasts;
  forecasts.reserve(scenes.size());
  for (const std::unique_ptr<PreparedScene>& prepared : scenes) {
    // Only scenes from Prepare above reach here, so the downcast is safe.
    forecasts.push_back(std::move(static_cast<PreparedForecast&>(*prepared).forecast));
    forecasts.back().timings = prepared->timings;
    forecasts.back().model = {info_.name, info_.version, info_.trained};
  }
  return forecasts;
}

}  // namespace hivt::serving

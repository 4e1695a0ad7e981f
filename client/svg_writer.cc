#include "svg_writer.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <unordered_map>

#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>

namespace hivt::client {
namespace {

constexpr double kMarginM = 15.0;
constexpr double kPixelsPerMetre = 6.0;
constexpr double kMaxExtentM = 160.0;  // frame around the forecast agents, not the whole map

struct Box {
  double min_x = INFINITY, min_y = INFINITY, max_x = -INFINITY, max_y = -INFINITY;
  void Add(double x, double y) {
    min_x = std::min(min_x, x);
    min_y = std::min(min_y, y);
    max_x = std::max(max_x, x);
    max_y = std::max(max_y, y);
  }
  bool Contains(double x, double y) const {
    return x >= min_x && x <= max_x && y >= min_y && y <= max_y;
  }
};

class Canvas {
 public:
  explicit Canvas(const Box& box) : box_(box) {}
  std::string Point(double x, double y) const {
    return absl::StrFormat("%.1f,%.1f", (x - box_.min_x) * kPixelsPerMetre,
                           (box_.max_y - y) * kPixelsPerMetre);
  }
  double Width() const { return (box_.max_x - box_.min_x) * kPixelsPerMetre; }
  double Height() const { return (box_.max_y - box_.min_y) * kPixelsPerMetre; }

 private:
  Box box_;
};

}  // namespace

absl::Status WriteForecastSvg(const std::filesystem::path& path,
                              const scene::ScenarioFile& scenario,
                              const std::vector<map::LanePolyline>& lanes,
                              const v1::SceneForecast& forecast) {
  std::unordered_map<std::string, size_t> agent_index;
  for (size_t i = 0; i < scenario.scene.agents.size(); ++i) {
    agent_index[scenario.scene.agents[i].track_id] = i;
  }
  Box box;
  for (const v1::AgentForecast& agent : forecast.agents()) {
    for (const v1::Trajectory& trajectory : agent.trajectories()) {
      for (const v1::TrajectoryPoint& point : trajectory.points()) box.Add(point.x(), point.y());
    }
  }
  if (!std::isfinite(box.min_x)) {
    for (const scene::AgentInput& agent : scenario.scene.agents) {
      for (const scene::AgentState& state : agent.history) {
        if (state.valid) box.Add(state.x_m, state.y_m);
      }
    }
  }
  const double cx = 0.5 * (box.min_x + box.max_x), cy = 0.5 * (box.min_y + box.max_y);
  const double half =
      std::min(kMaxExtentM, 0.5 * std::max(box.max_x - box.min_x, box.max_y - box.min_y)) +
      kMarginM;
  box = Box{cx - half, cy - half, cx + half, cy + half};
  Canvas canvas(box);

  std::string svg = absl::StrFormat(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.0f\" height=\"%.0f\" "
      "viewBox=\"0 0 %.0f %.0f\">\n<rect width=\"100%%\" height=\"100%%\" fill=\"#ffffff\"/>\n",
      canvas.Width(), canvas.Height(), canvas.Width(), canvas.Height());
  absl::StrAppend(&svg, "<g fill=\"none\" stroke-linecap=\"round\">\n");
  for (const map::LanePolyline& lane : lanes) {
    std::string points;
    bool visible = false;
    for (const map::Point2& p : lane.points_city_m) {
      visible = visible || box.Contains(p.x_m, p.y_m);
      absl::StrAppend(&points, canvas.Point(p.x_m, p.y_m), " ");
    }
    if (!visible) continue;
    const bool intersection =
        !lane.segment_is_intersection.empty() && lane.segment_is_intersection.front() != 0;
    absl::StrAppend(&svg, "<polyline points=\"", points, "\" stroke=\"",
                    intersection ? "#e0b070" : "#c8c8c8", "\" stroke-width=\"4\"/>\n");
  }
  // Histories (grey for context, blue for forecast agents) and ground truth (green, dashed).
  std::unordered_map<std::string, bool> forecast_ids;
  for (const v1::AgentForecast& agent : forecast.agents()) forecast_ids[agent.track_id()] = true;
  for (size_t i = 0; i < scenario.scene.agents.size(); ++i) {
    const scene::AgentInput& agent = scenario.scene.agents[i];
    std::string history;
    for (const scene::AgentState& state : agent.history) {
      if (state.valid) absl::StrAppend(&history, canvas.Point(state.x_m, state.y_m), " ");
    }
    const bool forecast_agent = forecast_ids.count(agent.track_id) > 0;
    absl::StrAppend(&svg, "<polyline points=\"", history, "\" stroke=\"",
                    forecast_agent ? "#1f4e9c" : "#888888", "\" stroke-width=\"2\"/>\n");
    if (!forecast_agent) continue;
    std::string truth;
    for (const scene::AgentState& state : scenario.futures[i]) {
      if (state.valid) absl::StrAppend(&truth, canvas.Point(state.x_m, state.y_m), " ");
    }
    if (!truth.empty()) {
      absl::StrAppend(&svg, "<polyline points=\"", truth,
                      "\" stroke=\"#1a9c3a\" stroke-width=\"2\" stroke-dasharray=\"4 3\"/>\n");
    }
  }
  for (const v1::AgentForecast& agent : forecast.agents()) {
    for (const v1::Trajectory& trajectory : agent.trajectories()) {
      std::string points;
      for (const v1::TrajectoryPoint& point : trajectory.points()) {
        absl::StrAppend(&points, canvas.Point(point.x(), point.y()), " ");
      }
      const double opacity = 0.15 + 0.85 * trajectory.probability();
      absl::StrAppend(&svg, "<polyline points=\"", points,
                      absl::StrFormat("\" stroke=\"#d62728\" stroke-width=\"2\" "
                                      "stroke-opacity=\"%.2f\"/>\n",
                                      opacity));
    }
  }
  absl::StrAppend(&svg, "</g>\n");
  absl::StrAppend(
      &svg, absl::StrFormat("<text x=\"8\" y=\"18\" font-family=\"sans-serif\" font-size=\"14\">"
                            "%s · map %s · blue history, green truth, red forecasts "
                            "(opacity = probability)</text>\n</svg>\n",
                            forecast.scene_id(), v1::MapSource_Name(forecast.map_source_used())));
  std::ofstream out(path);
  if (!out) return absl::PermissionDeniedError(absl::StrCat(path.string(), ": cannot write"));
  out << svg;
  return out ? absl::OkStatus()
             : absl::DataLossError(absl::StrCat(path.string(), ": write failed"));
}

}  // namespace hivt::client

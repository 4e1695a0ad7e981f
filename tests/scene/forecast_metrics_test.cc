// Parity of the metrics with fixtures/metrics (preprocessing.md section 12): per-agent scores from
// the fixtures' decoded forecasts against the scenario's ground truth, and the group means.
#include "scene/forecast_metrics.h"

#include <fstream>
#include <map>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/csv.h"
#include "common/paths.h"
#include "scene/scenario_csv.h"
#include "support/fixture_paths.h"

namespace hivt::scene {
namespace {

// The fixture README's tolerance for ADE, FDE and brier.
constexpr double kToleranceM = 1e-4;

TEST(ForecastMetricsTest, ScoresMatchTheMetricFixturesPerAgentAndPerGroup) {
  const std::filesystem::path fixtures = ::hivt::testing::FixturePath("fixtures/metrics");
  if (!std::filesystem::exists(fixtures / "metrics.json")) {
    GTEST_SKIP() << "shared fixtures not found at " << fixtures << " (set HIVT_SHARED_DIR)";
  }
  absl::StatusOr<ScenarioFile> scenario = ReadScenarioCsv(
      SourceDir() / "data/scenes/0a1e6f0a-1817-4a98-b02e-db8c9327d151/scenario.csv");
  ASSERT_TRUE(scenario.ok()) << scenario.status();
  std::map<std::string, size_t> agent_of_track;
  for (size_t i = 0; i < scenario->scene.agents.size(); ++i) {
    agent_of_track[scenario->scene.agents[i].track_id] = i;
  }
  const nlohmann::json expected = nlohmann::json::parse(std::ifstream(fixtures / "metrics.json"));

  for (const std::string set : {"cv_fan", "cv_fan_noisy", "misranked"}) {
    // node -> ranked modes from decoded.csv
    std::map<int, AgentForecast> forecasts;
    absl::StatusOr<CsvTable> decoded = CsvTable::Read(fixtures / set / "decoded.csv");
    ASSERT_TRUE(decoded.ok()) << decoded.status();
    for (size_t r = 0; r < decoded->num_rows(); ++r) {
      const std::map<std::string, std::string> row = decoded->NamedRow(r);
      AgentForecast& forecast = forecasts[std::stoi(row.at("node"))];
      const size_t rank = std::stoul(row.at("rank"));
      if (forecast.modes.size() <= rank) forecast.modes.resize(rank + 1);
      forecast.modes[rank].probability = std::stod(row.at("prob"));
      forecast.modes[rank].points_m.push_back({std::stod(row.at("x")), std::stod(row.at("y"))});
    }
    std::map<int, std::string> track_of_node;
    std::map<std::string, MetricAccumulator> groups;  // "<group>/k<k>"
    absl::StatusOr<CsvTable> agent_metrics = CsvTable::Read(fixtures / set / "agent_metrics.csv");
    ASSERT_TRUE(agent_metrics.ok()) << agent_metrics.status();
    for (size_t r = 0; r < agent_metrics->num_rows(); ++r) {
      const std::map<std::string, std::string> row = agent_metrics->NamedRow(r);
      const int node = std::stoi(row.at("node"));
      const int k = std::stoi(row.at("k"));
      const size_t agent = agent_of_track.at(row.at("track_id"));
      std::vector<std::array<double, 2>> truth;
      for (const AgentState& state : scenario->futures[agent])
        truth.push_back({state.x_m, state.y_m});
      const AgentScore score = ScoreAgent(forecasts.at(node), truth, k);
      const std::string where = set + " node " + row.at("node") + " k" + row.at("k");
      EXPECT_EQ(score.best_rank, std::stoi(row.at("best_rank"))) << where;
      EXPECT_NEAR(score.best_probability, std::stod(row.at("best_prob")), 1e-6) << where;
      EXPECT_NEAR(score.min_ade_m, std::stod(row.at("min_ade")), kToleranceM) << where;
      EXPECT_NEAR(score.min_fde_m, std::stod(row.at("min_fde")), kToleranceM) << where;
      EXPECT_EQ(score.miss, row.at("miss") == "1") << where;
      EXPECT_NEAR(score.brier_min_fde_m, std::stod(row.at("brier_min_fde")), kToleranceM) << where;
      const std::string k_key = "k" + row.at("k");
      for (const auto& [group, nodes] : expected["groups"].items()) {
        for (int member : nodes) {
          if (member == node) groups[group + "/" + k_key].Add(score);
        }
      }
    }
    for (const auto& [k_key, by_group] : expected["sets"][set]["metrics"].items()) {
      for (const auto& [group, want] : by_group.items()) {
        const MetricSummary got = groups[group + "/" + k_key].Summary();
        const std::string where = set + " " + group + " " + k_key;
        EXPECT_EQ(got.count, want["count"].get<int>()) << where;
        EXPECT_NEAR(got.min_ade_m, want["min_ade"].get<double>(), kToleranceM) << where;
        EXPECT_NEAR(got.min_fde_m, want["min_fde"].get<double>(), kToleranceM) << where;
        EXPECT_NEAR(got.miss_rate, want["miss_rate"].get<double>(), 1e-12) << where;
        EXPECT_NEAR(got.brier_min_fde_m, want["brier_min_fde"].get<double>(), kToleranceM) << where;
      }
    }
  }
}

TEST(ForecastMetricsTest, BestModeIsTheBestEndpointNotTheBestAverage) {
  // Mode 0 ends 1 m off but is 3 m off on the way; mode 1 is exact until it ends 1.5 m off.
  AgentForecast forecast;
  forecast.modes.resize(2);
  forecast.modes[0].probability = 0.5;
  forecast.modes[0].points_m = {{3, 0}, {1, 0}};
  forecast.modes[1].probability = 0.5;
  forecast.modes[1].points_m = {{0, 0}, {1.5, 0}};
  const AgentScore score = ScoreAgent(forecast, {{0, 0}, {0, 0}}, 2);
  EXPECT_EQ(score.best_rank, 0);
  EXPECT_DOUBLE_EQ(score.min_fde_m, 1.0);
  EXPECT_DOUBLE_EQ(score.min_ade_m, 2.0);
  EXPECT_DOUBLE_EQ(score.brier_min_fde_m, 1.25);
  EXPECT_FALSE(score.miss);
}

}  // namespace
}  // namespace hivt::scene

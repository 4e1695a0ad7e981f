// EvalReport: what each agent counts towards (groups by category, its class and "all"), metrics
// per horizon from the first steps of the 6 s best mode, the CSV round trip and its errors, and
// the chart's content per label.
#include "eval_report.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace hivt::client {
namespace {

using ::testing::HasSubstr;

// A straight truth at 1 m per step and one mode `offset_m` to its left throughout.
void AddAgent(EvalReport& report, double offset_m, scene::ObjectType type, int category) {
  std::vector<std::array<double, 2>> truth;
  scene::AgentForecast forecast;
  forecast.modes.resize(6);
  for (int k = 0; k < 6; ++k) forecast.modes[k].probability = 1.0 / 6.0;
  for (int t = 1; t <= scene::kFutureSteps; ++t) {
    truth.push_back({static_cast<double>(t), 0.0});
    for (scene::ForecastMode& mode : forecast.modes) {
      mode.points_m.push_back({static_cast<double>(t), offset_m * (t <= 30 ? 0.0 : 1.0)});
    }
  }
  report.Add(forecast, truth, type, category);
}

TEST(EvalReportTest, CountsEachAgentInItsGroupsAndClassAtEveryHorizon) {
  EvalReport report;
  AddAgent(report, 1.0, scene::ObjectType::kVehicle, 3);     // focal
  AddAgent(report, 3.0, scene::ObjectType::kPedestrian, 1);  // unscored
  EXPECT_EQ(report.Summary({"all", "all", 6, 60}).count, 2);
  EXPECT_EQ(report.Summary({"scored", "all", 6, 60}).count, 1);
  EXPECT_EQ(report.Summary({"focal", "vehicle", 1, 60}).count, 1);
  EXPECT_EQ(report.Summary({"all", "pedestrian", 6, 60}).count, 1);
  EXPECT_EQ(report.Summary({"focal", "pedestrian", 6, 60}).count, 0);
  // The modes leave the truth after 3 s: errors count from the 4 s horizon on.
  EXPECT_DOUBLE_EQ(report.Summary({"all", "all", 6, 30}).min_fde_m, 0.0);
  EXPECT_DOUBLE_EQ(report.Summary({"all", "all", 6, 40}).min_fde_m, 2.0);
  EXPECT_DOUBLE_EQ(report.Summary({"all", "vehicle", 6, 60}).min_fde_m, 1.0);
  EXPECT_DOUBLE_EQ(report.Summary({"all", "all", 6, 60}).miss_rate, 0.5);
}

// Spec 12: every horizon follows the mode that is best at 6 s. Mode 0 is exact for 3 s and
// then leaves the truth (10 m off at 6 s); mode 1 runs 1 m beside it throughout. At 3 s mode 0
// would be best, but the 6 s best is mode 1, so the 3 s row reads 1 m, not 0 m.
TEST(EvalReportTest, EveryHorizonScoresTheBestModeAtSixSeconds) {
  std::vector<std::array<double, 2>> truth;
  scene::AgentForecast forecast;
  forecast.modes.resize(6);
  const double probabilities[] = {0.5, 0.3, 0.05, 0.05, 0.05, 0.05};
  for (int k = 0; k < 6; ++k) forecast.modes[k].probability = probabilities[k];
  for (int t = 1; t <= scene::kFutureSteps; ++t) {
    const double x = static_cast<double>(t);
    truth.push_back({x, 0.0});
    const double drift = t <= 30 ? 0.0 : 10.0 * (t - 30) / 30.0;
    forecast.modes[0].points_m.push_back({x, drift});
    forecast.modes[1].points_m.push_back({x, 1.0});
    for (int k = 2; k < 6; ++k) forecast.modes[k].points_m.push_back({x, 50.0});
  }
  EvalReport report;
  report.Add(forecast, truth, scene::ObjectType::kVehicle, 3);
  const scene::MetricSummary at_3s = report.Summary({"all", "all", 6, 30});
  EXPECT_DOUBLE_EQ(at_3s.min_fde_m, 1.0) << "the 6 s best mode's error at 3 s";
  EXPECT_DOUBLE_EQ(at_3s.min_ade_m, 1.0);
  EXPECT_DOUBLE_EQ(at_3s.miss_rate, 0.0);
  EXPECT_DOUBLE_EQ(at_3s.brier_min_fde_m, 1.0 + 0.7 * 0.7);
  const scene::MetricSummary at_6s = report.Summary({"all", "all", 6, 60});
  EXPECT_DOUBLE_EQ(at_6s.min_fde_m, 1.0);
  EXPECT_DOUBLE_EQ(at_6s.brier_min_fde_m, 1.0 + 0.7 * 0.7);
  // k = 1 is mode 0 at every horizon: exact until 3 s, 10 m off at 6 s.
  EXPECT_DOUBLE_EQ(report.Summary({"all", "all", 1, 30}).min_fde_m, 0.0);
  EXPECT_DOUBLE_EQ(report.Summary({"all", "all", 1, 60}).min_fde_m, 10.0);
  EXPECT_DOUBLE_EQ(report.Summary({"all", "all", 1, 60}).miss_rate, 1.0);
}

TEST(EvalReportTest, CsvRowsReadBack) {
  EvalReport report;
  AddAgent(report, 1.0, scene::ObjectType::kVehicle, 2);
  absl::StatusOr<std::vector<EvalRow>> rows = ParseEvalCsv(report.Csv("hd"), "hd.csv");
  ASSERT_TRUE(rows.ok()) << rows.status();
  // 2 groups x 2 classes x 2 k x 6 horizons.
  ASSERT_EQ(rows->size(), 48u);
  bool found = false;
  for (const EvalRow& row : *rows) {
    EXPECT_EQ(row.label, "hd");
    if (row.key.group == "scored" && row.key.agent_class == "vehicle" && row.key.k == 6 &&
        row.key.horizon_steps == 60) {
      found = true;
      EXPECT_EQ(row.summary.count, 1);
      EXPECT_NEAR(row.summary.min_fde_m, 1.0, 1e-4);
    }
  }
  EXPECT_TRUE(found);
}

TEST(EvalReportTest, MalformedCsvIsNamedByLineAndField) {
  const std::string header =
      "label,group,class,k,horizon_s,count,min_ade_m,min_fde_m,miss_rate,brier_min_fde_m\n";
  EXPECT_THAT(ParseEvalCsv("a,b\n", "x.csv").status().message(), HasSubstr("x.csv:1"));
  EXPECT_THAT(ParseEvalCsv(header + "hd,all,all,6,6,3,1,2,0\n", "x.csv").status().message(),
              HasSubstr("x.csv:2: expected 10 fields"));
  EXPECT_THAT(ParseEvalCsv(header + "hd,all,all,six,6,3,1,2,0,1\n", "x.csv").status().message(),
              HasSubstr("k: not an integer"));
  EXPECT_FALSE(ParseEvalCsv("", "x.csv").ok());
}

TEST(EvalReportTest, ChartShowsEveryLabelAndClass) {
  EvalReport hd, cv;
  AddAgent(hd, 1.0, scene::ObjectType::kVehicle, 2);
  AddAgent(cv, 4.0, scene::ObjectType::kVehicle, 2);
  AddAgent(cv, 4.0, scene::ObjectType::kCyclist, 1);
  std::vector<EvalRow> rows = *ParseEvalCsv(hd.Csv("hd"), "hd.csv");
  const std::vector<EvalRow> more = *ParseEvalCsv(cv.Csv("constant velocity"), "cv.csv");
  rows.insert(rows.end(), more.begin(), more.end());
  const std::string svg = EvalChartSvg(rows);
  EXPECT_THAT(svg, HasSubstr("<svg"));
  EXPECT_THAT(svg, HasSubstr(">hd</text>"));
  EXPECT_THAT(svg, HasSubstr(">constant velocity</text>"));
  EXPECT_THAT(svg, HasSubstr(">cyclist</text>"));
  EXPECT_THAT(svg, HasSubstr("<title>hd vehicle: 1.000 m</title>"));
  EXPECT_THAT(svg, HasSubstr("<title>constant velocity vehicle: 4.000 m</title>"));
}

}  // namespace
}  // namespace hivt::client

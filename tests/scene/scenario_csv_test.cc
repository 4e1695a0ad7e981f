#include "scene/scenario_csv.h"

#include <fstream>
#include <iterator>
#include <string>

#include <gtest/gtest.h>

#include "common/paths.h"

namespace hivt::scene {
namespace {

const std::filesystem::path kScene =
    SourceDir() / "data/scenes/0a1e6f0a-1817-4a98-b02e-db8c9327d151/scenario.csv";

std::filesystem::path WriteCsv(const std::string& name, const std::string& body) {
  const std::filesystem::path path = std::filesystem::temp_directory_path() / name;
  std::ofstream(path) << body;
  return path;
}

constexpr const char* kHeader =
    "observed,track_id,object_type,object_category,timestep,position_x,position_y,heading,"
    "velocity_x,velocity_y,scenario_id,focal_track_id,city,start_timestamp,end_timestamp,"
    "num_timestamps\n";

TEST(ScenarioCsvTest, ReadsTheBundledScenarioWithHistoriesFuturesAndRoles) {
  absl::StatusOr<ScenarioFile> file = ReadScenarioCsv(kScene);
  ASSERT_TRUE(file.ok()) << file.status();
  EXPECT_EQ(file->scenario_id, "0a1e6f0a-1817-4a98-b02e-db8c9327d151");
  EXPECT_EQ(file->focal_track_id, "138951");
  EXPECT_EQ(file->scene.city, City::kAustin);
  ASSERT_EQ(file->scene.agents.size(), 58u);  // every track of the file, in first-seen order
  ASSERT_EQ(file->futures.size(), 58u);
  const AgentInput* focal = nullptr;
  for (const AgentInput& agent : file->scene.agents) {
    ASSERT_EQ(agent.history.size(), static_cast<size_t>(kHistorySteps));
    if (agent.track_id == "138951") focal = &agent;
  }
  ASSERT_NE(focal, nullptr);
  EXPECT_EQ(focal->role, AgentRole::kFocal);
  // preprocessing.md 13.1 quotes these positions of the focal agent.
  EXPECT_NEAR(focal->history[kNowStep].x_m, -421.9219115809, 1e-9);  // quoted to 10 decimals
  EXPECT_NEAR(focal->history[kNowStep].y_m, 1445.4824613183, 1e-9);
}

TEST(ScenarioCsvTest, NamesLineAndColumnOfANonNumericValue) {
  const auto path =
      WriteCsv("hivt_bad_value.csv",
               std::string(kHeader) + "True,7,vehicle,2,0,1.0,abc,0,0,0,s,7,austin,0,0,110\n");
  absl::StatusOr<ScenarioFile> file = ReadScenarioCsv(path);
  ASSERT_EQ(file.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(file.status().message().find(path.string() + ":2: column position_y"),
            std::string::npos)
      << file.status();
}

TEST(ScenarioCsvTest, NamesAMissingColumn) {
  const auto path = WriteCsv("hivt_missing_column.csv", "track_id,object_type\n7,vehicle\n");
  absl::StatusOr<ScenarioFile> file = ReadScenarioCsv(path);
  ASSERT_EQ(file.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(file.status().message().find("object_category"), std::string::npos) << file.status();
}

TEST(ScenarioCsvTest, RejectsAnUnknownObjectType) {
  const auto path =
      WriteCsv("hivt_bad_type.csv",
               std::string(kHeader) + "True,7,hovercraft,2,0,1.0,2.0,0,0,0,s,7,austin,0,0,110\n");
  absl::StatusOr<ScenarioFile> file = ReadScenarioCsv(path);
  EXPECT_NE(file.status().message().find("column object_type: unknown type 'hovercraft'"),
            std::string::npos)
      << file.status();
}

TEST(ScenarioCsvTest, RejectsATimeStepOutsideTheScenario) {
  const auto path =
      WriteCsv("hivt_bad_step.csv",
               std::string(kHeader) + "True,7,vehicle,2,110,1.0,2.0,0,0,0,s,7,austin,0,0,110\n");
  EXPECT_NE(ReadScenarioCsv(path).status().message().find("column timestep"), std::string::npos);
}

TEST(ScenarioCsvTest, RejectsARepeatedTrackAndTimeStep) {
  const auto path =
      WriteCsv("hivt_repeated.csv", std::string(kHeader) +
                                        "True,7,vehicle,2,3,1.0,2.0,0,0,0,s,7,austin,0,0,110\n"
                                        "True,7,vehicle,2,3,1.5,2.0,0,0,0,s,7,austin,0,0,110\n");
  EXPECT_NE(ReadScenarioCsv(path).status().message().find("second row for track 7"),
            std::string::npos);
}

TEST(ScenarioCsvTest, FindsColumnsByNameInAnyOrderWithQuotesAndSpaces) {
  const std::string text =
      "city,position_y,position_x,timestep,object_category,object_type,track_id,heading,"
      "velocity_x,velocity_y,scenario_id,focal_track_id,note\n"
      "austin, 2.5 ,\t1.25,7,3,vehicle,\"7\",,0.5,-1,s,7,\"a, \"\"quoted\"\" note\"\n";
  absl::StatusOr<ScenarioFile> file = ParseScenarioCsv(text, "reordered.csv");
  ASSERT_TRUE(file.ok()) << file.status();
  ASSERT_EQ(file->scene.agents.size(), 1u);
  const AgentInput& agent = file->scene.agents[0];
  EXPECT_EQ(agent.track_id, "7");
  EXPECT_EQ(agent.role, AgentRole::kFocal);
  const AgentState& state = agent.history[7];
  EXPECT_TRUE(state.valid);
  EXPECT_EQ(state.x_m, 1.25);
  EXPECT_EQ(state.y_m, 2.5);
  EXPECT_FALSE(state.heading_rad.has_value());
  EXPECT_EQ(state.velocity_x_mps, 0.5);
  EXPECT_EQ(state.velocity_y_mps, -1.0);
  EXPECT_FALSE(agent.history[6].valid);
}

TEST(ScenarioCsvTest, ReadingAFileEqualsParsingItsText) {
  std::ifstream in(kScene, std::ios::binary);
  const std::string text(std::istreambuf_iterator<char>(in), {});
  absl::StatusOr<ScenarioFile> parsed = ParseScenarioCsv(text, "bundled.csv");
  absl::StatusOr<ScenarioFile> read = ReadScenarioCsv(kScene);
  ASSERT_TRUE(parsed.ok() && read.ok()) << parsed.status() << read.status();
  ASSERT_EQ(parsed->scene.agents.size(), read->scene.agents.size());
  for (size_t i = 0; i < read->scene.agents.size(); ++i) {
    for (int t = 0; t < kHistorySteps; ++t) {
      EXPECT_EQ(parsed->scene.agents[i].history[t].x_m, read->scene.agents[i].history[t].x_m);
    }
  }
}

TEST(ScenarioCsvTest, NamesTheLineOfAShortRow) {
  absl::StatusOr<ScenarioFile> file = ParseScenarioCsv(
      std::string(kHeader) + "True,7,vehicle,2,0,1.0,2.0,0,0,0,s,7,austin,0,0,110\nTrue,7\n",
      "short.csv");
  ASSERT_EQ(file.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(file.status().message().find("short.csv:3: 2 fields"), std::string::npos)
      << file.status();
}

TEST(ScenarioCsvTest, RejectsAnUnclosedQuote) {
  absl::StatusOr<ScenarioFile> file = ParseScenarioCsv(
      std::string(kHeader) + "True,\"7,vehicle,2,0,1.0,2.0,0,0,0,s,7,austin,0,0,110\n",
      "quote.csv");
  ASSERT_EQ(file.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(file.status().message().find("quote.csv:2: "), std::string::npos) << file.status();
}

TEST(ScenarioCsvTest, RejectsTextWithoutRows) {
  EXPECT_EQ(ParseScenarioCsv("", "empty.csv").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(ParseScenarioCsv(kHeader, "header.csv").status().message().find("no rows"),
            std::string::npos);
}

TEST(ScenarioCsvTest, MissingFileIsNotFound) {
  EXPECT_EQ(ReadScenarioCsv("/nonexistent/scenario.csv").status().code(),
            absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace hivt::scene

// ModeIdTracker: stable mode ids across a session's answers (docs/api.md 5.2 "Modes").
#include "scene/mode_ids.h"

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/error_reason.h"

namespace hivt::scene {
namespace {

constexpr int64_t kStartNs = 1'000'000'000'000;
constexpr int64_t kStepNs = kForecastStepNs;

// A hypothesis as a path in absolute time: origin + velocity * (seconds since kStartNs).
struct Path {
  std::array<double, 2> origin_m;
  std::array<double, 2> velocity_mps;
};

// The mode forecast at `timestamp_ns` that follows `path`: one point per step after it.
ForecastMode ModeOnPath(const Path& path, int64_t timestamp_ns, double probability,
                        int steps = kFutureSteps) {
  ForecastMode mode;
  mode.probability = probability;
  for (int j = 0; j < steps; ++j) {
    const double t_s = static_cast<double>(timestamp_ns + (j + 1) * kStepNs - kStartNs) * 1e-9;
    mode.points_m.push_back({path.origin_m[0] + path.velocity_mps[0] * t_s,
                             path.origin_m[1] + path.velocity_mps[1] * t_s});
    mode.scales_m.push_back({1.0, 1.0});
  }
  return mode;
}

AgentForecast Agent(const std::string& track_id, std::vector<ForecastMode> modes) {
  AgentForecast agent;
  agent.track_id = track_id;
  agent.modes = std::move(modes);
  return agent;
}

const Path kStraight{{0.0, 0.0}, {10.0, 0.0}};
const Path kLeft{{0.0, 0.0}, {8.0, 4.0}};
const Path kRight{{0.0, 0.0}, {8.0, -4.0}};

std::vector<AgentForecast> ThreeModesAt(int64_t timestamp_ns) {
  return {
      Agent("car", {ModeOnPath(kStraight, timestamp_ns, 0.5), ModeOnPath(kLeft, timestamp_ns, 0.3),
                    ModeOnPath(kRight, timestamp_ns, 0.2)})};
}

std::vector<uint32_t> IdsOf(const AgentForecast& agent) {
  std::vector<uint32_t> ids;
  for (const ForecastMode& mode : agent.modes) ids.push_back(mode.mode_id);
  return ids;
}

bool AllIdsAbove(const AgentForecast& agent, uint32_t floor) {
  for (const ForecastMode& mode : agent.modes) {
    if (mode.mode_id <= floor) return false;
  }
  return true;
}

TEST(ModeIdTrackerTest, FirstAssignReturnsFalseAndLaterOnesTrue) {
  ModeIdTracker tracker(ModeIdOptions{});
  std::vector<AgentForecast> first = ThreeModesAt(kStartNs);
  EXPECT_FALSE(tracker.Assign(kStartNs, first));
  std::vector<AgentForecast> second = ThreeModesAt(kStartNs + kStepNs);
  EXPECT_TRUE(tracker.Assign(kStartNs + kStepNs, second));
}

TEST(ModeIdTrackerTest, GivesDistinctIdsOfAtLeastOneOnTheFirstAnswer) {
  ModeIdTracker tracker(ModeIdOptions{});
  std::vector<AgentForecast> agents = ThreeModesAt(kStartNs);
  agents.push_back(Agent("bike", {ModeOnPath(kStraight, kStartNs, 1.0)}));
  tracker.Assign(kStartNs, agents);
  EXPECT_EQ(IdsOf(agents[0]), (std::vector<uint32_t>{1, 2, 3}));
  EXPECT_EQ(IdsOf(agents[1]), (std::vector<uint32_t>{4}));
}

TEST(ModeIdTrackerTest, ModesShiftedByTheElapsedTimeKeepTheirIdsWhenTheirRankingSwaps) {
  ModeIdTracker tracker(ModeIdOptions{});
  std::vector<AgentForecast> first = ThreeModesAt(kStartNs);
  tracker.Assign(kStartNs, first);
  const int64_t later_ns = kStartNs + 5 * kStepNs;  // 5 m along straight: only the shift matches
  // Right became the most probable, straight the least.
  std::vector<AgentForecast> second = {
      Agent("car", {ModeOnPath(kRight, later_ns, 0.6), ModeOnPath(kLeft, later_ns, 0.3),
                    ModeOnPath(kStraight, later_ns, 0.1)})};
  tracker.Assign(later_ns, second);
  EXPECT_EQ(second[0].modes[0].mode_id, first[0].modes[2].mode_id) << "right";
  EXPECT_EQ(second[0].modes[1].mode_id, first[0].modes[1].mode_id) << "left";
  EXPECT_EQ(second[0].modes[2].mode_id, first[0].modes[0].mode_id) << "straight";
}

TEST(ModeIdTrackerTest, InterpolatesThePreviousTrajectoryWhenTheElapsedTimeIsNotWholeSteps) {
  ModeIdOptions options;
  options.match_threshold_m = 0.01;  // without interpolation, straight would be 0.5 m off
  ModeIdTracker tracker(options);
  std::vector<AgentForecast> first = ThreeModesAt(kStartNs);
  tracker.Assign(kStartNs, first);
  const int64_t later_ns = kStartNs + kStepNs * 3 / 2;
  std::vector<AgentForecast> second = ThreeModesAt(later_ns);
  tracker.Assign(later_ns, second);
  EXPECT_EQ(IdsOf(second[0]), IdsOf(first[0]));
}

TEST(ModeIdTrackerTest, AModeMovedBeyondTheThresholdGetsAFreshIdAndOneWithinKeepsIt) {
  ModeIdTracker tracker(ModeIdOptions{});  // 2 m
  std::vector<AgentForecast> first = ThreeModesAt(kStartNs);
  tracker.Assign(kStartNs, first);
  const int64_t later_ns = kStartNs + kStepNs;
  std::vector<AgentForecast> second = ThreeModesAt(later_ns);
  for (std::array<double, 2>& point : second[0].modes[0].points_m) point[1] += 2.5;
  for (std::array<double, 2>& point : second[0].modes[1].points_m) point[1] += 1.5;
  tracker.Assign(later_ns, second);
  EXPECT_GT(second[0].modes[0].mode_id, 3u) << "straight, 2.5 m off";
  EXPECT_EQ(second[0].modes[1].mode_id, first[0].modes[1].mode_id) << "left, 1.5 m off";
  EXPECT_EQ(second[0].modes[2].mode_id, first[0].modes[2].mode_id) << "right, unmoved";
}

TEST(ModeIdTrackerTest, MatchesOneToOneSoOnlyTheNearerOfTwoNewModesKeepsTheOldId) {
  ModeIdTracker tracker(ModeIdOptions{});
  std::vector<AgentForecast> first = {Agent("car", {ModeOnPath(kStraight, kStartNs, 1.0)})};
  tracker.Assign(kStartNs, first);
  const int64_t later_ns = kStartNs + kStepNs;
  std::vector<AgentForecast> second = {
      Agent("car", {ModeOnPath(kStraight, later_ns, 0.6), ModeOnPath(kStraight, later_ns, 0.4)})};
  for (std::array<double, 2>& point : second[0].modes[0].points_m) point[1] += 1.0;
  for (std::array<double, 2>& point : second[0].modes[1].points_m) point[1] += 0.5;
  tracker.Assign(later_ns, second);
  EXPECT_EQ(second[0].modes[1].mode_id, first[0].modes[0].mode_id) << "the nearer, rank 1";
  EXPECT_EQ(second[0].modes[0].mode_id, 2u) << "the farther, rank 0, gets the next fresh id";
}

TEST(ModeIdTrackerTest, TwoNewModesEquallyNearOneOldGiveItToTheBetterRanked) {
  ModeIdTracker tracker(ModeIdOptions{});
  std::vector<AgentForecast> first = {Agent("car", {ModeOnPath(kStraight, kStartNs, 1.0)})};
  tracker.Assign(kStartNs, first);
  const int64_t later_ns = kStartNs + kStepNs;
  std::vector<AgentForecast> second = {
      Agent("car", {ModeOnPath(kStraight, later_ns, 0.5), ModeOnPath(kStraight, later_ns, 0.5)})};
  tracker.Assign(later_ns, second);
  EXPECT_EQ(IdsOf(second[0]), (std::vector<uint32_t>{1, 2}));
}

TEST(ModeIdTrackerTest, FewerModesKeepTheirIdsAndMoreModesGetFreshOnes) {
  ModeIdTracker tracker(ModeIdOptions{});
  std::vector<AgentForecast> first = ThreeModesAt(kStartNs);
  tracker.Assign(kStartNs, first);

  const int64_t second_ns = kStartNs + kStepNs;
  std::vector<AgentForecast> fewer = {
      Agent("car", {ModeOnPath(kLeft, second_ns, 0.7), ModeOnPath(kStraight, second_ns, 0.3)})};
  tracker.Assign(second_ns, fewer);
  EXPECT_EQ(IdsOf(fewer[0]),
            (std::vector<uint32_t>{first[0].modes[1].mode_id, first[0].modes[0].mode_id}));

  const int64_t third_ns = second_ns + kStepNs;
  std::vector<AgentForecast> more = ThreeModesAt(third_ns);
  tracker.Assign(third_ns, more);
  EXPECT_EQ(more[0].modes[0].mode_id, first[0].modes[0].mode_id) << "straight continues";
  EXPECT_EQ(more[0].modes[1].mode_id, first[0].modes[1].mode_id) << "left continues";
  EXPECT_EQ(more[0].modes[2].mode_id, 4u) << "right was dropped a frame ago: fresh";
}

TEST(ModeIdTrackerTest, ComparesOnlyTheTimesBothHorizonsCover) {
  ModeIdTracker tracker(ModeIdOptions{});
  std::vector<AgentForecast> first = {
      Agent("car", {ModeOnPath(kStraight, kStartNs, 1.0, /*steps=*/10)})};
  tracker.Assign(kStartNs, first);
  const int64_t later_ns = kStartNs + kStepNs;
  std::vector<AgentForecast> second = {Agent("car", {ModeOnPath(kStraight, later_ns, 1.0)})};
  // Beyond the previous horizon the new mode turns away; those times do not count.
  for (size_t j = 9; j < second[0].modes[0].points_m.size(); ++j) {
    second[0].modes[0].points_m[j][1] += 50.0;
  }
  tracker.Assign(later_ns, second);
  EXPECT_EQ(second[0].modes[0].mode_id, first[0].modes[0].mode_id);
}

TEST(ModeIdTrackerTest, NoTimeOverlapGivesFreshIds) {
  ModeIdTracker tracker(ModeIdOptions{});
  std::vector<AgentForecast> first = ThreeModesAt(kStartNs);
  tracker.Assign(kStartNs, first);
  const int64_t past_horizon_ns = kStartNs + kFutureSteps * kStepNs;
  std::vector<AgentForecast> second = ThreeModesAt(past_horizon_ns);
  EXPECT_TRUE(tracker.Assign(past_horizon_ns, second));
  EXPECT_TRUE(AllIdsAbove(second[0], 3)) << "the previous horizon ended at this timestamp";
}

TEST(ModeIdTrackerTest, ATimestampNotAfterThePreviousGivesFreshIds) {
  ModeIdTracker tracker(ModeIdOptions{});
  std::vector<AgentForecast> first = ThreeModesAt(kStartNs);
  tracker.Assign(kStartNs, first);
  std::vector<AgentForecast> same = ThreeModesAt(kStartNs);
  tracker.Assign(kStartNs, same);
  EXPECT_TRUE(AllIdsAbove(same[0], 3)) << "same timestamp";
  // The points do not matter here; only the timestamps do.
  std::vector<AgentForecast> earlier = ThreeModesAt(kStartNs);
  tracker.Assign(INT64_MIN, earlier);
  EXPECT_TRUE(AllIdsAbove(earlier[0], 6)) << "the earliest timestamp";
  std::vector<AgentForecast> far_later = ThreeModesAt(kStartNs);
  tracker.Assign(INT64_MAX, far_later);
  EXPECT_TRUE(AllIdsAbove(far_later[0], 9)) << "the latest timestamp, long after";
}

TEST(ModeIdTrackerTest, FreshIdsNeverRepeatAnEarlierId) {
  ModeIdTracker tracker(ModeIdOptions{});
  std::set<uint32_t> seen;
  for (int frame = 0; frame < 50; ++frame) {
    const int64_t timestamp_ns = kStartNs + frame * kStepNs;
    // "jumpy" moves 10 m every frame, so its modes get fresh ids; "steady" keeps its id.
    std::vector<AgentForecast> agents = {Agent("jumpy", {ModeOnPath(kStraight, timestamp_ns, 0.5),
                                                         ModeOnPath(kLeft, timestamp_ns, 0.5)}),
                                         Agent("steady", {ModeOnPath(kRight, timestamp_ns, 1.0)})};
    for (ForecastMode& mode : agents[0].modes) {
      for (std::array<double, 2>& point : mode.points_m) point[0] += 10.0 * frame;
    }
    tracker.Assign(timestamp_ns, agents);
    for (const ForecastMode& mode : agents[0].modes) {
      EXPECT_GE(mode.mode_id, 1u) << "frame " << frame;
      EXPECT_TRUE(seen.insert(mode.mode_id).second) << "id " << mode.mode_id << ", frame " << frame;
    }
    if (frame == 0) seen.insert(agents[1].modes[0].mode_id);
    EXPECT_EQ(agents[1].modes[0].mode_id, 3u) << "frame " << frame;
  }
}

TEST(ModeIdTrackerTest, AnAgentAbsentFromAnAnswerIsForgotten) {
  ModeIdTracker tracker(ModeIdOptions{});
  std::vector<AgentForecast> first = ThreeModesAt(kStartNs);
  first.push_back(Agent("bike", {ModeOnPath(kStraight, kStartNs, 1.0)}));
  tracker.Assign(kStartNs, first);
  const int64_t second_ns = kStartNs + kStepNs;
  std::vector<AgentForecast> without_bike = ThreeModesAt(second_ns);
  tracker.Assign(second_ns, without_bike);
  const int64_t third_ns = second_ns + kStepNs;
  std::vector<AgentForecast> bike_back = {Agent("bike", {ModeOnPath(kStraight, third_ns, 1.0)})};
  tracker.Assign(third_ns, bike_back);
  EXPECT_EQ(bike_back[0].modes[0].mode_id, 5u);
}

TEST(ModeIdTrackerTest, ForgetGivesTheTrackFreshIds) {
  ModeIdTracker tracker(ModeIdOptions{});
  std::vector<AgentForecast> first = ThreeModesAt(kStartNs);
  first.push_back(Agent("bike", {ModeOnPath(kStraight, kStartNs, 1.0)}));
  tracker.Assign(kStartNs, first);
  tracker.Forget("car");
  const int64_t later_ns = kStartNs + kStepNs;
  std::vector<AgentForecast> second = ThreeModesAt(later_ns);
  second.push_back(Agent("bike", {ModeOnPath(kStraight, later_ns, 1.0)}));
  tracker.Assign(later_ns, second);
  EXPECT_EQ(IdsOf(second[0]), (std::vector<uint32_t>{5, 6, 7})) << "car, forgotten";
  EXPECT_EQ(second[1].modes[0].mode_id, 4u) << "bike, kept";
}

TEST(ModeIdTrackerTest, SeedContinuesIdsAndMovesTheCounterAboveThem) {
  ModeIdTracker tracker(ModeIdOptions{});
  std::vector<AgentForecast> seeded = ThreeModesAt(kStartNs);
  seeded[0].modes[0].mode_id = 7;
  seeded[0].modes[1].mode_id = 40;
  seeded[0].modes[2].mode_id = 3;
  ASSERT_TRUE(tracker.Seed(kStartNs, seeded).ok());
  const int64_t later_ns = kStartNs + kStepNs;
  std::vector<AgentForecast> next = ThreeModesAt(later_ns);
  next.push_back(Agent("bike", {ModeOnPath(kStraight, later_ns, 1.0)}));
  EXPECT_TRUE(tracker.Assign(later_ns, next)) << "a seeded tracker continues";
  EXPECT_EQ(IdsOf(next[0]), (std::vector<uint32_t>{7, 40, 3}));
  EXPECT_EQ(next[1].modes[0].mode_id, 41u) << "the first fresh id is above every seeded one";
}

TEST(ModeIdTrackerTest, SeedRejectsARepeatedIdAModeWithoutPointsOrIdAndChangesNothing) {
  struct Case {
    std::string name;
    void (*spoil)(AgentForecast&);
    std::string field;
  };
  const std::vector<Case> cases = {
      {"repeated id", [](AgentForecast& a) { a.modes[2].mode_id = a.modes[0].mode_id; },
       "open.previous_forecast.agents[0].trajectories[2].mode_id"},
      {"no points", [](AgentForecast& a) { a.modes[1].points_m.clear(); },
       "open.previous_forecast.agents[0].trajectories[1].points"},
      {"no id", [](AgentForecast& a) { a.modes[0].mode_id = 0; },
       "open.previous_forecast.agents[0].trajectories[0].mode_id"},
  };
  for (const Case& c : cases) {
    ModeIdTracker tracker(ModeIdOptions{});
    std::vector<AgentForecast> first = ThreeModesAt(kStartNs);
    tracker.Assign(kStartNs, first);
    std::vector<AgentForecast> seeded = ThreeModesAt(kStartNs);
    for (size_t i = 0; i < seeded[0].modes.size(); ++i) seeded[0].modes[i].mode_id = 100 + i;
    c.spoil(seeded[0]);
    const absl::Status status = tracker.Seed(kStartNs, seeded);
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << c.name;
    EXPECT_NE(status.message().find(c.field), std::string::npos) << c.name << ": " << status;
    const int64_t later_ns = kStartNs + kStepNs;
    std::vector<AgentForecast> next = ThreeModesAt(later_ns);
    tracker.Assign(later_ns, next);
    EXPECT_EQ(IdsOf(next[0]), IdsOf(first[0])) << c.name << ": the earlier answer still counts";
  }
}

TEST(ModeIdTrackerTest, SeedRejectsARepeatedTrackId) {
  ModeIdTracker tracker(ModeIdOptions{});
  std::vector<AgentForecast> seeded = {Agent("car", {ModeOnPath(kStraight, kStartNs, 1.0)}),
                                       Agent("car", {ModeOnPath(kLeft, kStartNs, 1.0)})};
  seeded[0].modes[0].mode_id = 1;
  seeded[1].modes[0].mode_id = 2;
  const absl::Status status = tracker.Seed(kStartNs, seeded);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("open.previous_forecast.agents[1].track_id"), std::string::npos)
      << status;
}

TEST(ModeIdTrackerTest, RestartsNumberingAndContinuesNothingWhenIdsRunOut) {
  ModeIdTracker tracker(ModeIdOptions{});
  std::vector<AgentForecast> seeded = {Agent("car", {ModeOnPath(kStraight, kStartNs, 1.0)})};
  seeded[0].modes[0].mode_id = UINT32_MAX;
  ASSERT_TRUE(tracker.Seed(kStartNs, seeded).ok());
  const int64_t later_ns = kStartNs + kStepNs;
  std::vector<AgentForecast> next = {
      Agent("car", {ModeOnPath(kStraight, later_ns, 0.5), ModeOnPath(kLeft, later_ns, 0.5)})};
  EXPECT_FALSE(tracker.Assign(later_ns, next)) << "the ids do not continue";
  EXPECT_EQ(IdsOf(next[0]), (std::vector<uint32_t>{1, 2}));
}

TEST(ModeIdTrackerTest, ApproximateBytesGrowWithTheRememberedModes) {
  ModeIdTracker tracker(ModeIdOptions{});
  const int64_t empty_bytes = tracker.ApproximateBytes();
  std::vector<AgentForecast> agents = ThreeModesAt(kStartNs);
  tracker.Assign(kStartNs, agents);
  EXPECT_GE(tracker.ApproximateBytes() - empty_bytes,
            static_cast<int64_t>(size_t{3} * kFutureSteps * sizeof(std::array<double, 2>)));
}

TEST(ModeIdOptionsTest, RejectsANegativeOrNonFiniteThreshold) {
  for (const double threshold_m : {-1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    ModeIdOptions options;
    options.match_threshold_m = threshold_m;
    const absl::Status status = options.Validate();
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << threshold_m;
    EXPECT_NE(status.message().find("sessions.mode_match_threshold_m"), std::string::npos)
        << threshold_m;
  }
  EXPECT_TRUE(ModeIdOptions{}.Validate().ok());
}

}  // namespace
}  // namespace hivt::scene

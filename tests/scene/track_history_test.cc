#include "scene/track_history.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <absl/strings/str_cat.h>
#include <gtest/gtest.h>

#include "common/error_reason.h"

namespace hivt::scene {
namespace {

constexpr int64_t kMs = 1'000'000;
constexpr int64_t kStepNs = 100 * kMs;
// A Unix-epoch timestamp, so the arithmetic is exercised near the int64 range tracker clocks use.
constexpr int64_t kEpochNs = 1'700'000'000'000'000'000;
constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

TrackedObject Object(std::string track_id, double x_m, double y_m = 0.0) {
  TrackedObject object;
  object.track_id = std::move(track_id);
  object.object_type = ObjectType::kVehicle;
  object.x_m = x_m;
  object.y_m = y_m;
  return object;
}

TrackedObject WithRole(TrackedObject object, AgentRole role) {
  object.role = role;
  return object;
}

TrackedFrame Frame(int64_t timestamp_ns, std::vector<TrackedObject> objects = {}) {
  return TrackedFrame{timestamp_ns, std::move(objects)};
}

FrameApplied ApplyOk(TrackHistories& histories, const TrackedFrame& frame) {
  absl::StatusOr<FrameApplied> applied = histories.Apply(frame);
  EXPECT_TRUE(applied.ok()) << applied.status();
  return applied.ok() ? *std::move(applied) : FrameApplied{};
}

// The agent of `track_id`; fails the test when there is none.
AgentInput AgentOf(const TrackHistories& histories, const std::string& track_id) {
  for (AgentInput& agent : histories.Agents()) {
    if (agent.track_id == track_id) return std::move(agent);
  }
  ADD_FAILURE() << "no agent " << track_id;
  return AgentInput{};
}

// The history slot of `timestamp_ns` on the grid ending at `now_ns`.
int StepAt(int64_t timestamp_ns, int64_t now_ns) {
  return kNowStep - static_cast<int>((now_ns - timestamp_ns) / kStepNs);
}

std::vector<std::string> TrackIds(const std::vector<AgentInput>& agents) {
  std::vector<std::string> ids;
  ids.reserve(agents.size());
  for (const AgentInput& agent : agents) ids.push_back(agent.track_id);
  return ids;
}

void ExpectSameAgents(const std::vector<AgentInput>& actual,
                      const std::vector<AgentInput>& expected) {
  ASSERT_EQ(TrackIds(actual), TrackIds(expected));
  for (size_t i = 0; i < actual.size(); ++i) {
    EXPECT_EQ(actual[i].role, expected[i].role);
    EXPECT_EQ(actual[i].object_type, expected[i].object_type);
    ASSERT_EQ(actual[i].history.size(), expected[i].history.size());
    for (size_t t = 0; t < actual[i].history.size(); ++t) {
      EXPECT_EQ(actual[i].history[t].valid, expected[i].history[t].valid);
      EXPECT_EQ(actual[i].history[t].x_m, expected[i].history[t].x_m);
      EXPECT_EQ(actual[i].history[t].y_m, expected[i].history[t].y_m);
    }
  }
}

TEST(TrackHistoryTest, HasNoAgentsBeforeTheFirstFrame) {
  TrackHistories histories{TrackHistoryOptions()};
  EXPECT_TRUE(histories.empty());
  EXPECT_TRUE(histories.Agents().empty());
}

TEST(TrackHistoryTest, ExactTenHertzInputReproducesTheStatesBitForBit) {
  TrackHistories histories{TrackHistoryOptions()};
  constexpr int kFrames = 60;
  std::vector<TrackedObject> sent;
  for (int k = 0; k < kFrames; ++k) {
    TrackedObject object = Object("A", 10.0 * std::sin(0.37 * k) + 0.1 / 3.0, 0.7 * k - 3.1);
    object.heading_rad = std::remainder(0.9 * k, 2.0 * M_PI);
    object.velocity_x_mps = 0.3 * k + 1.0 / 7.0;
    object.velocity_y_mps = -0.2 * k;
    sent.push_back(object);
    ApplyOk(histories, Frame(kEpochNs + k * kStepNs, {object}));
  }
  const AgentInput agent = AgentOf(histories, "A");
  ASSERT_EQ(agent.history.size(), static_cast<size_t>(kHistorySteps));
  for (int step = 0; step < kHistorySteps; ++step) {
    const TrackedObject& expected = sent[kFrames - kHistorySteps + step];
    const AgentState& state = agent.history[step];
    EXPECT_TRUE(state.valid) << step;
    EXPECT_EQ(state.x_m, expected.x_m) << step;
    EXPECT_EQ(state.y_m, expected.y_m) << step;
    EXPECT_EQ(state.heading_rad, expected.heading_rad) << step;
    EXPECT_EQ(state.velocity_x_mps, expected.velocity_x_mps) << step;
    EXPECT_EQ(state.velocity_y_mps, expected.velocity_y_mps) << step;
  }
}

TEST(TrackHistoryTest, JitteredTimestampsAreInterpolatedBetweenTheBracketingObservations) {
  TrackHistories histories{TrackHistoryOptions()};
  TrackedObject first = Object("A", 0.0);
  TrackedObject second = Object("A", 2.6);
  second.heading_rad = 0.1;
  second.velocity_x_mps = 1.0;
  TrackedObject third = Object("A", 3.8, 1.2);
  third.heading_rad = 0.4;
  third.velocity_x_mps = 4.0;
  ApplyOk(histories, Frame(kEpochNs, {first}));
  ApplyOk(histories, Frame(kEpochNs + 130 * kMs, {second}));
  ApplyOk(histories, Frame(kEpochNs + 250 * kMs, {third}));

  const AgentInput agent = AgentOf(histories, "A");
  // 250 ms: the third observation exactly.
  EXPECT_TRUE(agent.history[kNowStep].valid);
  EXPECT_EQ(agent.history[kNowStep].x_m, 3.8);
  // 150 ms: 20 of the 120 ms from the second to the third.
  const AgentState& at_150 = agent.history[kNowStep - 1];
  EXPECT_TRUE(at_150.valid);
  EXPECT_NEAR(at_150.x_m, 2.8, 1e-12);
  EXPECT_NEAR(at_150.y_m, 0.2, 1e-12);
  EXPECT_NEAR(at_150.heading_rad.value_or(-1.0), 0.15, 1e-12);
  EXPECT_NEAR(at_150.velocity_x_mps.value_or(-1.0), 1.5, 1e-12);
  EXPECT_FALSE(at_150.velocity_y_mps.has_value());
  // 50 ms: 50 of the 130 ms from the first to the second; only the second has a heading.
  const AgentState& at_50 = agent.history[kNowStep - 2];
  EXPECT_TRUE(at_50.valid);
  EXPECT_NEAR(at_50.x_m, 1.0, 1e-12);
  EXPECT_EQ(at_50.heading_rad, 0.1);
  // -50 ms: before the first observation.
  EXPECT_FALSE(agent.history[kNowStep - 3].valid);
}

// Track A every 100 ms from 0 to 1000 ms except at `missing_ms`; the grid ends at 1000 ms.
AgentInput TrackWithMissingFrames(const std::vector<int64_t>& missing_ms) {
  TrackHistories histories{TrackHistoryOptions()};
  for (int64_t ms = 0; ms <= 1000; ms += 100) {
    std::vector<TrackedObject> objects;
    if (std::find(missing_ms.begin(), missing_ms.end(), ms) == missing_ms.end()) {
      objects.push_back(Object("A", 0.01 * static_cast<double>(ms)));
    }
    ApplyOk(histories, Frame(kEpochNs + ms * kMs, std::move(objects)));
  }
  return AgentOf(histories, "A");
}

TEST(TrackHistoryTest, AGapLongerThanTheInterpolationLimitLeavesInvalidSteps) {
  const AgentInput agent = TrackWithMissingFrames({400, 500, 600});  // 400 ms between 300 and 700
  const int64_t now = 1000 * kMs;
  EXPECT_TRUE(agent.history[StepAt(300 * kMs, now)].valid);
  EXPECT_FALSE(agent.history[StepAt(400 * kMs, now)].valid);
  EXPECT_FALSE(agent.history[StepAt(500 * kMs, now)].valid);
  EXPECT_FALSE(agent.history[StepAt(600 * kMs, now)].valid);
  EXPECT_TRUE(agent.history[StepAt(700 * kMs, now)].valid);
}

TEST(TrackHistoryTest, AGapUpToTheInterpolationLimitIsFilled) {
  const AgentInput agent = TrackWithMissingFrames({400, 500});  // 300 ms between 300 and 600
  const int64_t now = 1000 * kMs;
  const AgentState& at_400 = agent.history[StepAt(400 * kMs, now)];
  const AgentState& at_500 = agent.history[StepAt(500 * kMs, now)];
  EXPECT_TRUE(at_400.valid);
  EXPECT_TRUE(at_500.valid);
  EXPECT_NEAR(at_400.x_m, 4.0, 1e-12);
  EXPECT_NEAR(at_500.x_m, 5.0, 1e-12);
}

TEST(TrackHistoryTest, ATrackAbsentFromTheLastFrameIsKeptButNotValidNow) {
  TrackHistories histories{TrackHistoryOptions()};
  ApplyOk(histories, Frame(kEpochNs, {Object("A", 0.0), Object("B", 5.0)}));
  ApplyOk(histories, Frame(kEpochNs + kStepNs, {Object("A", 1.0), Object("B", 5.0)}));
  ApplyOk(histories, Frame(kEpochNs + 2 * kStepNs, {Object("B", 5.0)}));

  const AgentInput absent = AgentOf(histories, "A");
  EXPECT_FALSE(absent.history[kNowStep].valid);
  EXPECT_TRUE(absent.history[kNowStep - 1].valid);
  EXPECT_TRUE(AgentOf(histories, "B").history[kNowStep].valid);
  EXPECT_EQ(histories.live_tracks(), 2);
}

TEST(TrackHistoryTest, ATrackNotSeenForLongerThanTheTimeoutEnds) {
  TrackHistories histories{TrackHistoryOptions()};  // 1 s
  ApplyOk(histories, Frame(kEpochNs, {Object("A", 0.0), Object("B", 5.0)}));
  for (int64_t ms = 100; ms <= 1000; ms += 100) {
    const FrameApplied applied = ApplyOk(histories, Frame(kEpochNs + ms * kMs, {Object("B", 5.0)}));
    EXPECT_TRUE(applied.ended_track_ids.empty()) << ms;
  }
  EXPECT_EQ(histories.live_tracks(), 2);

  const FrameApplied applied = ApplyOk(histories, Frame(kEpochNs + 1100 * kMs, {Object("B", 5.0)}));
  EXPECT_EQ(applied.ended_track_ids, std::vector<std::string>{"A"});
  EXPECT_EQ(TrackIds(histories.Agents()), std::vector<std::string>{"B"});
}

TEST(TrackHistoryTest, AgentsKeepTheOrderTheirTracksWereFirstSeen) {
  TrackHistories histories{TrackHistoryOptions()};
  ApplyOk(histories, Frame(kEpochNs, {Object("C", 0.0)}));
  ApplyOk(histories, Frame(kEpochNs + kStepNs, {Object("B", 0.0), Object("A", 0.0)}));
  ApplyOk(histories,
          Frame(kEpochNs + 2 * kStepNs, {Object("A", 0.0), Object("C", 0.0), Object("B", 0.0)}));
  EXPECT_EQ(TrackIds(histories.Agents()), (std::vector<std::string>{"C", "B", "A"}));

  // C and A time out; D comes after the B that stays.
  ApplyOk(histories, Frame(kEpochNs + 2000 * kMs, {Object("D", 0.0), Object("B", 0.0)}));
  EXPECT_EQ(TrackIds(histories.Agents()), (std::vector<std::string>{"B", "D"}));
}

TEST(TrackHistoryTest, TimestampsThatDoNotIncreaseAreRefusedAndChangeNothing) {
  TrackHistories histories{TrackHistoryOptions()};
  ApplyOk(histories, Frame(7, {Object("A", 1.0)}));
  const std::vector<AgentInput> before = histories.Agents();
  const int64_t bytes_before = histories.ApproximateBytes();

  const absl::StatusOr<FrameApplied> backwards = histories.Apply(Frame(5, {Object("B", 2.0)}));
  EXPECT_EQ(backwards.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(backwards.status().message(),
            "invalid_frame: frame.timestamp_ns: 5 is not after the previous frame's 7");
  const absl::StatusOr<FrameApplied> equal = histories.Apply(Frame(7, {Object("A", 2.0)}));
  EXPECT_EQ(equal.status().message(),
            "invalid_frame: frame.timestamp_ns: 7 is not after the previous frame's 7");

  EXPECT_EQ(histories.last_timestamp_ns(), 7);
  EXPECT_EQ(histories.ApproximateBytes(), bytes_before);
  ExpectSameAgents(histories.Agents(), before);
}

TEST(TrackHistoryTest, AFrameWithOneBadObjectAddsNothingOfItsOtherObjects) {
  TrackHistories histories{TrackHistoryOptions()};
  ApplyOk(histories, Frame(kEpochNs, {Object("A", 1.0)}));
  const std::vector<AgentInput> before = histories.Agents();

  const absl::StatusOr<FrameApplied> applied = histories.Apply(
      Frame(kEpochNs + kStepNs, {Object("A", 2.0), Object("B", 3.0), Object("C", kNan)}));
  EXPECT_EQ(applied.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(histories.last_timestamp_ns(), kEpochNs);
  ExpectSameAgents(histories.Agents(), before);
}

TEST(TrackHistoryTest, EachBadFieldOfAFrameIsNamed) {
  struct BadFrame {
    std::function<void(TrackedFrame&)> spoil;
    std::string field;
    std::string what;
  };
  TrackHistoryOptions options;
  options.max_objects_per_frame = 3;
  const std::vector<BadFrame> bad_frames = {
      {[](TrackedFrame& f) { f.objects.push_back(Object("D", 0.0)); }, "frame.objects",
       "4 objects exceed the limit of 3 (limits.max_agents_per_scene)"},
      {[](TrackedFrame& f) { f.objects[1].track_id.clear(); }, "frame.objects[1].track_id",
       "empty"},
      {[](TrackedFrame& f) { f.objects[1].track_id = std::string(65, 'a'); },
       "frame.objects[1].track_id", "longer than 64 bytes"},
      {[](TrackedFrame& f) { f.objects[2].track_id = "A"; }, "frame.objects[2].track_id",
       "duplicate track id 'A'"},
      {[](TrackedFrame& f) { f.objects[1].x_m = kNan; }, "frame.objects[1].x", "not finite"},
      {[](TrackedFrame& f) { f.objects[1].y_m = -kInf; }, "frame.objects[1].y", "not finite"},
      {[](TrackedFrame& f) { f.objects[1].x_m = 2e6; }, "frame.objects[1].x",
       "beyond the frame's bound"},
      {[](TrackedFrame& f) { f.objects[1].heading_rad = kNan; }, "frame.objects[1].heading_rad",
       "not finite"},
      {[](TrackedFrame& f) { f.objects[1].velocity_x_mps = kInf; },
       "frame.objects[1].velocity_x_mps", "not finite"},
      {[](TrackedFrame& f) { f.objects[1].velocity_y_mps = kNan; },
       "frame.objects[1].velocity_y_mps", "not finite"},
  };
  for (const BadFrame& bad : bad_frames) {
    TrackHistories histories(options);
    TrackedFrame frame = Frame(kEpochNs, {Object("A", 0.0), Object("B", 1.0), Object("C", 2.0)});
    bad.spoil(frame);
    const absl::Status status = histories.Apply(frame).status();
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << bad.field;
    EXPECT_EQ(ReasonOf(status), ErrorReason::kInvalidFrame) << status;
    EXPECT_NE(status.message().find(bad.field + ": "), std::string::npos) << status;
    EXPECT_NE(status.message().find(bad.what), std::string::npos) << status;
    EXPECT_TRUE(histories.empty()) << bad.field;
  }
}

TEST(TrackHistoryTest, AFocalOrAvRoleMovesToTheTrackThatClaimsIt) {
  TrackHistories histories{TrackHistoryOptions()};
  ApplyOk(histories, Frame(kEpochNs, {WithRole(Object("A", 0.0), AgentRole::kFocal),
                                      Object("B", 5.0), WithRole(Object("C", 9.0), AgentRole::kAv),
                                      WithRole(Object("D", 9.0), AgentRole::kScored)}));
  ApplyOk(histories, Frame(kEpochNs + kStepNs,
                           {Object("A", 0.0), WithRole(Object("B", 5.0), AgentRole::kFocal),
                            Object("C", 9.0), Object("D", 9.0), Object("E", 20.0)}));
  EXPECT_EQ(AgentOf(histories, "A").role, AgentRole::kOther);
  EXPECT_EQ(AgentOf(histories, "B").role, AgentRole::kFocal);
  EXPECT_EQ(AgentOf(histories, "C").role, AgentRole::kAv);      // kept: no role given
  EXPECT_EQ(AgentOf(histories, "D").role, AgentRole::kScored);  // kept
  EXPECT_EQ(AgentOf(histories, "E").role, AgentRole::kOther);   // new without a role

  ApplyOk(histories, Frame(kEpochNs + 2 * kStepNs, {WithRole(Object("E", 20.0), AgentRole::kAv)}));
  EXPECT_EQ(AgentOf(histories, "C").role, AgentRole::kOther);
  EXPECT_EQ(AgentOf(histories, "E").role, AgentRole::kAv);
}

TEST(TrackHistoryTest, TwoFocalOrTwoAvObjectsInOneFrameAreRefused) {
  for (const AgentRole role : {AgentRole::kFocal, AgentRole::kAv}) {
    TrackHistories histories{TrackHistoryOptions()};
    const absl::Status status = histories
                                    .Apply(Frame(kEpochNs, {WithRole(Object("A", 0.0), role),
                                                            WithRole(Object("B", 1.0), role)}))
                                    .status();
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(status.message().find("frame.objects[1].role: a second"), std::string::npos)
        << status;
    EXPECT_TRUE(histories.empty());
  }
}

TEST(TrackHistoryTest, TheTrackTakesTheNewestObservationsType) {
  TrackHistories histories{TrackHistoryOptions()};
  ApplyOk(histories, Frame(kEpochNs, {Object("A", 0.0)}));
  TrackedObject bus = Object("A", 1.0);
  bus.object_type = ObjectType::kBus;
  ApplyOk(histories, Frame(kEpochNs + kStepNs, {bus}));
  EXPECT_EQ(AgentOf(histories, "A").object_type, ObjectType::kBus);
}

TEST(TrackHistoryTest, AMoveFasterThanTheSpeedLimitRestartsTheHistory) {
  TrackHistories histories{TrackHistoryOptions()};  // 100 m/s: 10 m per 100 ms, plus 1 m noise
  ApplyOk(histories, Frame(kEpochNs, {Object("A", 0.0)}));
  const FrameApplied within = ApplyOk(histories, Frame(kEpochNs + kStepNs, {Object("A", 10.9)}));
  EXPECT_TRUE(within.restarted_track_ids.empty());
  EXPECT_TRUE(AgentOf(histories, "A").history[kNowStep - 1].valid);

  const FrameApplied jump = ApplyOk(histories, Frame(kEpochNs + 2 * kStepNs, {Object("A", 22.0)}));
  EXPECT_EQ(jump.restarted_track_ids, std::vector<std::string>{"A"});
  const AgentInput agent = AgentOf(histories, "A");
  EXPECT_TRUE(agent.history[kNowStep].valid);
  EXPECT_EQ(agent.history[kNowStep].x_m, 22.0);
  EXPECT_FALSE(agent.history[kNowStep - 1].valid);
}

TEST(TrackHistoryTest, MoreLiveTracksThanTheLimitAreRefused) {
  TrackHistoryOptions options;
  options.max_tracks = 2;
  TrackHistories histories(options);
  ApplyOk(histories, Frame(kEpochNs, {Object("A", 0.0), Object("B", 1.0)}));

  const absl::Status status =
      histories.Apply(Frame(kEpochNs + kStepNs, {Object("C", 2.0)})).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(ReasonOf(status), ErrorReason::kSessionLimit);
  EXPECT_NE(status.message().find("sessions.max_tracks (2)"), std::string::npos) << status;
  EXPECT_EQ(TrackIds(histories.Agents()), (std::vector<std::string>{"A", "B"}));
  EXPECT_EQ(histories.last_timestamp_ns(), kEpochNs);

  // Tracks that time out at the frame no longer count.
  const FrameApplied applied =
      ApplyOk(histories, Frame(kEpochNs + 1100 * kMs, {Object("C", 2.0), Object("D", 3.0)}));
  EXPECT_EQ(applied.ended_track_ids, (std::vector<std::string>{"A", "B"}));
  EXPECT_EQ(TrackIds(histories.Agents()), (std::vector<std::string>{"C", "D"}));
}

TEST(TrackHistoryTest, MemoryStaysBoundedOverTenThousandFrames) {
  TrackHistories histories{TrackHistoryOptions()};
  constexpr int kTracks = 20;
  int64_t bytes_after_warmup = 0;
  for (int frame = 0; frame < 10'000; ++frame) {
    // 10 Hz with up to 40 ms of jitter, and one track whose id changes every 5 s (ids churn).
    const int64_t timestamp_ns = kEpochNs + frame * kStepNs + (frame * 7919 % 41) * kMs;
    std::vector<TrackedObject> objects;
    objects.reserve(kTracks + 1);
    for (int track = 0; track < kTracks; ++track) {
      objects.push_back(Object(absl::StrCat("track-", track), 0.5 * frame + track));
    }
    objects.push_back(Object(absl::StrCat("churn-", frame / 50), 1.0));
    ApplyOk(histories, Frame(timestamp_ns, std::move(objects)));
    if (frame == 1000) bytes_after_warmup = histories.ApproximateBytes();
  }
  EXPECT_LE(histories.ApproximateBytes(), bytes_after_warmup);
  EXPECT_LE(histories.live_tracks(), kTracks + 2);
  const AgentInput agent = AgentOf(histories, "track-0");
  for (const AgentState& state : agent.history) EXPECT_TRUE(state.valid);
}

TEST(TrackHistoryTest, HeadingsAreInterpolatedOnTheShortestArc) {
  TrackHistories histories{TrackHistoryOptions()};
  TrackedObject before = Object("A", 0.0);
  before.heading_rad = 3.0;
  TrackedObject after = Object("A", 0.0);
  after.heading_rad = -2.9;
  ApplyOk(histories, Frame(kEpochNs, {before}));
  ApplyOk(histories, Frame(kEpochNs + 200 * kMs, {after}));

  // Halfway along the 0.383 rad arc through pi, not the 5.9 rad one through 0.
  const AgentState halfway = AgentOf(histories, "A").history[kNowStep - 1];
  ASSERT_TRUE(halfway.heading_rad.has_value());
  EXPECT_NEAR(*halfway.heading_rad, 0.05 - M_PI, 1e-12);
}

TEST(TrackHistoryTest, OptionsThatCannotWorkAreNamed) {
  const std::vector<std::pair<std::function<void(TrackHistoryOptions&)>, std::string>> cases = {
      {[](TrackHistoryOptions& o) { o.max_interpolation_gap_ns = -1; },
       "sessions.max_interpolation_gap_ms"},
      {[](TrackHistoryOptions& o) { o.track_timeout_ns = 0; }, "sessions.track_timeout_ms"},
      {[](TrackHistoryOptions& o) { o.max_speed_mps = kNan; }, "sessions.max_speed_mps"},
      {[](TrackHistoryOptions& o) { o.max_tracks = 0; }, "sessions.max_tracks"},
      {[](TrackHistoryOptions& o) { o.max_objects_per_frame = 0; }, "limits.max_agents_per_scene"},
      {[](TrackHistoryOptions& o) { o.max_track_id_bytes = 0; }, "limits.max_track_id_bytes"},
  };
  EXPECT_TRUE(TrackHistoryOptions().Validate().ok());
  for (const auto& [spoil, option] : cases) {
    TrackHistoryOptions options;
    spoil(options);
    const absl::Status status = options.Validate();
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << option;
    EXPECT_NE(status.message().find(option), std::string::npos) << status;
  }
}

}  // namespace
}  // namespace hivt::scene

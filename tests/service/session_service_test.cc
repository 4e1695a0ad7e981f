// Planner sessions (StreamForecasts) in-process behind a real gRPC server on 127.0.0.1:0, with
// the constant-velocity predictor behind the batcher: what each frame is answered with, in what
// order, and how a session ends.
#include "service/session_service.h"

#include <chrono>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <absl/time/clock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <prometheus/registry.h>

#include "common/clock.h"
#include "common/mutex.h"
#include "map/hd_map_store.h"
#include "service/services.h"
#include "serving/constant_velocity_predictor.h"
#include "serving/dynamic_batcher.h"
#include "serving/metrics.h"
#include "serving/scheduler.h"

namespace hivt::service {
namespace {

const absl::Duration kSafetyNet = absl::Seconds(60);
constexpr int64_t kStepNs = 100'000'000;

// The constant-velocity baseline behind a gate: RunBatch waits while the gate is closed.
class GatedPredictor final : public serving::Predictor {
 public:
  const serving::PredictorInfo& Info() const override { return inner_.Info(); }
  absl::StatusOr<std::unique_ptr<serving::PreparedScene>> Prepare(const scene::SceneInput& scene,
                                                                  absl::Time deadline) override {
    {
      hivt::MutexLock lock(&mu_);
      agents_seen_.push_back(scene.agents);
      last_scene_ = scene;
    }
    return inner_.Prepare(scene, deadline);
  }
  absl::StatusOr<std::vector<scene::SceneForecast>> RunBatch(
      std::vector<std::unique_ptr<serving::PreparedScene>> scenes) override {
    {
      hivt::MutexLock lock(&mu_);
      ++batches_started_;
    }
    open_.WaitForNotification();
    return inner_.RunBatch(std::move(scenes));
  }
  void Close() { open_.Reset(); }
  void Open() { open_.Notify(); }
  int BatchesStarted() {
    hivt::MutexLock lock(&mu_);
    return batches_started_;
  }
  // The agents of every scene prepared so far, in order.
  std::vector<std::vector<scene::AgentInput>> AgentsSeen() {
    hivt::MutexLock lock(&mu_);
    return agents_seen_;
  }
  // The last scene prepared.
  scene::SceneInput LastScene() {
    hivt::MutexLock lock(&mu_);
    return last_scene_;
  }

 private:
  // A notification that can be closed again (tests close it before a frame and open it later).
  class Gate {
   public:
    Gate() { Notify(); }
    void Notify() {
      hivt::MutexLock lock(&mu_);
      open_ = true;
    }
    void Reset() {
      hivt::MutexLock lock(&mu_);
      open_ = false;
    }
    void WaitForNotification() {
      hivt::MutexLock lock(&mu_);
      mu_.Await([this]() ABSL_NO_THREAD_SAFETY_ANALYSIS { return open_; });
    }

   private:
    hivt::Mutex mu_;
    bool open_ ABSL_GUARDED_BY(mu_) = true;
  };
  serving::ConstantVelocityPredictor inner_;
  Gate open_;
  hivt::Mutex mu_;
  int batches_started_ ABSL_GUARDED_BY(mu_) = 0;
  std::vector<std::vector<scene::AgentInput>> agents_seen_ ABSL_GUARDED_BY(mu_);
  scene::SceneInput last_scene_ ABSL_GUARDED_BY(mu_);
};

using Stream = grpc::ClientReaderWriter<v1::SessionRequest, v1::SessionResponse>;

v1::SessionRequest Open(int frame_deadline_ms = 5000) {
  v1::SessionRequest request;
  v1::SessionOpen* open = request.mutable_open();
  open->mutable_scene()->set_scene_id("planner-1");
  open->mutable_scene()->set_city(v1::CITY_PITTSBURGH);
  open->mutable_scene()->set_map_source(v1::MAP_SOURCE_NONE);
  open->set_frame_deadline_ms(frame_deadline_ms);
  return request;
}

// Frame `step` of two vehicles driving east at 10 m/s (the first focal) and north at 5 m/s.
v1::SessionFrame Frame(int step) {
  v1::SessionFrame frame;
  frame.set_timestamp_ns(1'000'000'000 + step * kStepNs);
  v1::TrackedObject* east = frame.add_objects();
  east->set_track_id("east");
  east->set_object_type(v1::OBJECT_TYPE_VEHICLE);
  east->set_role(v1::AGENT_ROLE_FOCAL);
  east->set_x(100.0 + 1.0 * step);
  east->set_y(200.0);
  v1::TrackedObject* north = frame.add_objects();
  north->set_track_id("north");
  north->set_object_type(v1::OBJECT_TYPE_VEHICLE);
  north->set_x(150.0);
  north->set_y(180.0 + 0.5 * step);
  return frame;
}

v1::SessionRequest FrameRequest(int step) {
  v1::SessionRequest request;
  *request.mutable_frame() = Frame(step);
  return request;
}

class SessionServiceTest : public ::testing::Test {
 protected:
  void Start(SessionOptions options = SessionOptions()) {
    map::HdMapStoreOptions store_options;
    hd_maps_ = *map::HdMapStore::Create(store_options);
    batcher_ = std::make_unique<serving::DynamicBatcher>(predictor_, serving::BatcherOptions(),
                                                         cpu_, device_, clock_,
                                                         metrics_.ForBatcher("cv", "cpu"));
    sessions_ = std::make_unique<SessionService>(options, *batcher_, hd_maps_.get(), cpu_,
                                                 scene::ValidationLimits(), metrics_);
    service_ = std::make_unique<PredictionServiceImpl>(*batcher_, predictor_.Info(),
                                                       scene::ValidationLimits(), metrics_,
                                                       16 << 20, sessions_.get());
    grpc::ServerBuilder builder;
    int port = 0;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
    builder.RegisterService(service_.get());
    server_ = builder.BuildAndStart();
    ASSERT_NE(server_, nullptr);
    stub_ = v1::PredictionService::NewStub(grpc::CreateChannel("127.0.0.1:" + std::to_string(port),
                                                               grpc::InsecureChannelCredentials()));
  }

  void TearDown() override {
    predictor_.Open();
    if (server_ != nullptr) server_->Shutdown(std::chrono::system_clock::now() + kSafetyNetChrono);
    if (batcher_ != nullptr) batcher_->Drain(absl::Now());
    device_.Stop();
    cpu_.Stop();
  }

  std::unique_ptr<Stream> Connect(grpc::ClientContext* context) {
    context->set_deadline(std::chrono::system_clock::now() + kSafetyNetChrono);
    return stub_->StreamForecasts(context);
  }

  // Opens a session and reads its SessionOpened.
  std::unique_ptr<Stream> OpenSession(grpc::ClientContext* context,
                                      const v1::SessionRequest& open = Open()) {
    std::unique_ptr<Stream> stream = Connect(context);
    EXPECT_TRUE(stream->Write(open));
    v1::SessionResponse response;
    EXPECT_TRUE(stream->Read(&response));
    EXPECT_TRUE(response.has_opened()) << response.DebugString();
    return stream;
  }

  v1::FrameAnswer Send(Stream& stream, int step) {
    EXPECT_TRUE(stream.Write(FrameRequest(step)));
    v1::SessionResponse response;
    EXPECT_TRUE(stream.Read(&response));
    EXPECT_TRUE(response.has_frame()) << response.DebugString();
    return response.frame();
  }

  double Metric(const std::string& name, const std::map<std::string, std::string>& labels) {
    for (const prometheus::MetricFamily& family : registry_.Collect()) {
      if (family.name != name) continue;
      for (const prometheus::ClientMetric& metric : family.metric) {
        std::map<std::string, std::string> have;
        for (const auto& label : metric.label) have[label.name] = label.value;
        if (have == labels) {
          return family.type == prometheus::MetricType::Gauge ? metric.gauge.value
                                                              : metric.counter.value;
        }
      }
    }
    return -1;
  }
  // Polls a server-side count that follows what the client has done.
  template <typename Predicate>
  void WaitUntil(Predicate done) {
    const absl::Time give_up = absl::Now() + kSafetyNet;
    while (!done() && absl::Now() < give_up) std::this_thread::yield();
    EXPECT_TRUE(done());
  }

  static constexpr std::chrono::seconds kSafetyNetChrono{60};
  prometheus::Registry registry_;
  serving::Metrics metrics_{registry_};
  GatedPredictor predictor_;
  RealClock clock_;
  serving::ThreadPoolScheduler cpu_{"prepare", 2};
  serving::ThreadPoolScheduler device_{"batch", 1};
  std::unique_ptr<map::HdMapStore> hd_maps_;
  std::unique_ptr<serving::DynamicBatcher> batcher_;
  std::unique_ptr<SessionService> sessions_;
  std::unique_ptr<PredictionServiceImpl> service_;
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<v1::PredictionService::Stub> stub_;
};

TEST_F(SessionServiceTest, EveryFrameIsAnsweredFromTheHistoriesTheServerKeeps) {
  Start();
  grpc::ClientContext context;
  std::unique_ptr<Stream> stream = OpenSession(&context);
  for (int step = 0; step < 12; ++step) {
    const v1::FrameAnswer answer = Send(*stream, step);
    EXPECT_EQ(answer.timestamp_ns(), Frame(step).timestamp_ns());
    EXPECT_EQ(answer.status().code(), 0) << answer.status().message();
    if (step == 0) continue;  // one observation: no velocity yet
    ASSERT_EQ(answer.forecast().agents_size(), 2) << answer.DebugString();
    EXPECT_EQ(answer.forecast().scene_id(), "planner-1");
    const v1::AgentForecast& east = answer.forecast().agents(0);
    EXPECT_EQ(east.track_id(), "east");
    ASSERT_EQ(east.trajectories_size(), 6);
    // The most probable constant-velocity mode goes on at 1 m per step from now.
    const v1::TrajectoryPoint& first = east.trajectories(0).points(0);
    EXPECT_NEAR(first.x(), 100.0 + step + 1.0, 1e-6);
    EXPECT_NEAR(first.y(), 200.0, 1e-6);
  }
  // The last frame's scene held the 12 steps on the 10 Hz grid, right-aligned.
  const std::vector<scene::AgentInput> agents = predictor_.AgentsSeen().back();
  ASSERT_EQ(agents.size(), 2u);
  ASSERT_EQ(agents[0].history.size(), static_cast<size_t>(scene::kHistorySteps));
  EXPECT_TRUE(agents[0].history[scene::kNowStep].valid);
  EXPECT_DOUBLE_EQ(agents[0].history[scene::kNowStep].x_m, 111.0);
  EXPECT_TRUE(agents[0].history[scene::kNowStep - 11].valid);
  EXPECT_FALSE(agents[0].history[scene::kNowStep - 12].valid);
  stream->WritesDone();
  EXPECT_TRUE(stream->Finish().ok());
}

TEST_F(SessionServiceTest, TheOpenNamesTheSessionsRegionInItsAnswerAndInitialMetadata) {
  Start();
  grpc::ClientContext context;
  std::unique_ptr<Stream> stream = Connect(&context);
  ASSERT_TRUE(stream->Write(Open()));
  v1::SessionResponse response;
  ASSERT_TRUE(stream->Read(&response));
  ASSERT_TRUE(response.has_opened()) << response.DebugString();
  EXPECT_EQ(response.opened().region(), "PIT");
  const auto found = context.GetServerInitialMetadata().find("x-hivt-region");
  ASSERT_NE(found, context.GetServerInitialMetadata().end());
  EXPECT_EQ(std::string(found->second.data(), found->second.size()), "PIT");
  EXPECT_EQ(Metric("hivt_scene_region_resolutions_total", {{"result", "city"}}), 1);
  stream->WritesDone();
  EXPECT_TRUE(stream->Finish().ok());
}

TEST_F(SessionServiceTest, EveryFrameOfASessionCarriesItsLanelet2MapInTheSessionsFrame) {
  Start();
  for (const bool inline_bytes : {false, true}) {
    SCOPED_TRACE(inline_bytes ? "inline" : "by name");
    v1::SessionRequest open = Open();
    v1::Scene* scene = open.mutable_open()->mutable_scene();
    scene->set_map_source(v1::MAP_SOURCE_LANELET2);
    if (inline_bytes) {
      scene->mutable_lanelet2_map()->set_osm_xml("<osm version='0.6'/>");
    } else {
      scene->mutable_lanelet2_map()->set_name("bloomfield");
    }
    grpc::ClientContext context;
    std::unique_ptr<Stream> stream = OpenSession(&context, open);
    Send(*stream, 0);
    Send(*stream, 1);
    const scene::SceneInput seen = predictor_.LastScene();
    EXPECT_EQ(seen.map_source, scene::MapSource::kLanelet2);
    EXPECT_EQ(seen.lanelet2_name, inline_bytes ? "" : "bloomfield");
    EXPECT_EQ(seen.lanelet2_xml, inline_bytes ? "<osm version='0.6'/>" : "");
    ASSERT_TRUE(seen.frame.has_value()) << "the frame an inline map is built in";
    EXPECT_EQ(seen.frame->code, "PIT");
    stream->WritesDone();
    EXPECT_TRUE(stream->Finish().ok());
  }
}

TEST_F(SessionServiceTest, ModeIdsStayWithTheirHypothesisFromFrameToFrame) {
  Start();
  grpc::ClientContext context;
  std::unique_ptr<Stream> stream = OpenSession(&context);
  std::vector<uint32_t> previous;
  for (int step = 0; step < 8; ++step) {
    const v1::FrameAnswer answer = Send(*stream, step);
    if (answer.forecast().agents_size() == 0) continue;
    std::vector<uint32_t> ids;
    for (const v1::Trajectory& trajectory : answer.forecast().agents(0).trajectories()) {
      EXPECT_GE(trajectory.mode_id(), 1u);
      ids.push_back(trajectory.mode_id());
    }
    if (!previous.empty() && step > 2) {
      EXPECT_EQ(ids, previous) << "step " << step;
      EXPECT_FALSE(answer.modes_restarted());
    }
    previous = ids;
  }
  stream->WritesDone();
  EXPECT_TRUE(stream->Finish().ok());
}

TEST_F(SessionServiceTest, ABadFrameIsRefusedAloneAndTheSessionGoesOn) {
  Start();
  grpc::ClientContext context;
  std::unique_ptr<Stream> stream = OpenSession(&context);
  EXPECT_EQ(Send(*stream, 3).status().code(), 0);
  const v1::FrameAnswer backwards = Send(*stream, 2);
  EXPECT_EQ(backwards.status().code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(backwards.status().reason(), "invalid_frame");
  EXPECT_NE(backwards.status().message().find("frame.timestamp_ns"), std::string::npos)
      << backwards.status().message();
  v1::SessionRequest unknown_type = FrameRequest(4);
  unknown_type.mutable_frame()->mutable_objects(1)->set_object_type(v1::OBJECT_TYPE_UNSPECIFIED);
  ASSERT_TRUE(stream->Write(unknown_type));
  v1::SessionResponse response;
  ASSERT_TRUE(stream->Read(&response));
  EXPECT_EQ(response.frame().status().code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(response.frame().status().message().find("frame.objects[1].object_type"),
            std::string::npos)
      << response.frame().status().message();
  // Nothing of the refused frames was kept: step 4 follows step 3.
  const v1::FrameAnswer next = Send(*stream, 4);
  EXPECT_EQ(next.status().code(), 0) << next.status().message();
  EXPECT_EQ(next.forecast().agents_size(), 2);
  stream->WritesDone();
  EXPECT_TRUE(stream->Finish().ok());
  EXPECT_EQ(Metric("hivt_session_frames_total", {{"result", "refused"}}), 2);
}

TEST_F(SessionServiceTest, ASessionMustStartWithAnOpenWithoutAgents) {
  Start();
  {
    grpc::ClientContext context;
    std::unique_ptr<Stream> stream = Connect(&context);
    ASSERT_TRUE(stream->Write(FrameRequest(0)));
    v1::SessionResponse response;
    EXPECT_FALSE(stream->Read(&response));
    const grpc::Status status = stream->Finish();
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find("open"), std::string::npos) << status.error_message();
  }
  {
    grpc::ClientContext context;
    std::unique_ptr<Stream> stream = Connect(&context);
    v1::SessionRequest open = Open();
    open.mutable_open()->mutable_scene()->add_agents()->set_track_id("a");
    ASSERT_TRUE(stream->Write(open));
    v1::SessionResponse response;
    EXPECT_FALSE(stream->Read(&response));
    const grpc::Status status = stream->Finish();
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find("open.scene.agents"), std::string::npos)
        << status.error_message();
  }
}

TEST_F(SessionServiceTest, AnOpenNamingAMapTheServerDoesNotHoldEndsNotFound) {
  Start();
  grpc::ClientContext context;
  std::unique_ptr<Stream> stream = Connect(&context);
  v1::SessionRequest open = Open();
  open.mutable_open()->mutable_scene()->set_map_source(v1::MAP_SOURCE_HD);
  open.mutable_open()->mutable_scene()->mutable_hd_map()->set_content_id("sha256:" +
                                                                         std::string(64, 'a'));
  ASSERT_TRUE(stream->Write(open));
  v1::SessionResponse response;
  EXPECT_FALSE(stream->Read(&response));
  const grpc::Status status = stream->Finish();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_NE(status.error_message().find("open.scene.hd_map.content_id"), std::string::npos)
      << status.error_message();
}

TEST_F(SessionServiceTest, FramesArrivingFasterThanAnsweredAreSkippedButTheirObservationsKept) {
  Start();
  grpc::ClientContext context;
  std::unique_ptr<Stream> stream = OpenSession(&context);
  EXPECT_EQ(Send(*stream, 0).status().code(), 0);
  predictor_.Close();
  for (int step = 1; step <= 4; ++step) ASSERT_TRUE(stream->Write(FrameRequest(step)));
  // Frame 1 is with the model; 2 and 3 were replaced while waiting; 4 waits.
  WaitUntil([&] { return Metric("hivt_session_frames_total", {{"result", "skipped"}}) == 2; });
  predictor_.Open();
  v1::SessionResponse first;
  ASSERT_TRUE(stream->Read(&first));
  EXPECT_EQ(first.frame().timestamp_ns(), Frame(1).timestamp_ns());
  EXPECT_EQ(first.frame().skipped_frames(), 0);
  v1::SessionResponse second;
  ASSERT_TRUE(stream->Read(&second));
  EXPECT_EQ(second.frame().timestamp_ns(), Frame(4).timestamp_ns());
  EXPECT_EQ(second.frame().skipped_frames(), 2);
  // The skipped frames' observations are in frame 4's histories.
  const std::vector<scene::AgentInput> agents = predictor_.AgentsSeen().back();
  for (int back = 0; back <= 4; ++back) {
    EXPECT_TRUE(agents[0].history[scene::kNowStep - back].valid) << back;
  }
  stream->WritesDone();
  EXPECT_TRUE(stream->Finish().ok());
}

TEST_F(SessionServiceTest, AHalfClosedSessionAnswersEveryFrameItReadThenEndsOk) {
  Start();
  grpc::ClientContext context;
  std::unique_ptr<Stream> stream = OpenSession(&context);
  predictor_.Close();
  ASSERT_TRUE(stream->Write(FrameRequest(0)));
  ASSERT_TRUE(stream->Write(FrameRequest(1)));
  ASSERT_TRUE(stream->WritesDone());
  WaitUntil([&] { return predictor_.BatchesStarted() == 1; });
  predictor_.Open();
  std::vector<int64_t> answered;
  v1::SessionResponse response;
  while (stream->Read(&response)) answered.push_back(response.frame().timestamp_ns());
  EXPECT_EQ(answered, (std::vector<int64_t>{Frame(0).timestamp_ns(), Frame(1).timestamp_ns()}));
  EXPECT_TRUE(stream->Finish().ok());
}

TEST_F(SessionServiceTest, AReconnectWithReplayContinuesTheModeIds) {
  Start();
  std::vector<v1::SessionFrame> sent;
  v1::SceneForecast last;
  {
    grpc::ClientContext context;
    std::unique_ptr<Stream> stream = OpenSession(&context);
    for (int step = 0; step < 6; ++step) {
      last = Send(*stream, step).forecast();
      sent.push_back(Frame(step));
    }
    stream->WritesDone();
    ASSERT_TRUE(stream->Finish().ok());
  }
  grpc::ClientContext context;
  v1::SessionRequest reopen = Open();
  for (const v1::SessionFrame& frame : sent) *reopen.mutable_open()->add_replay_frames() = frame;
  *reopen.mutable_open()->mutable_previous_forecast() = last;
  std::unique_ptr<Stream> stream = OpenSession(&context, reopen);
  const v1::FrameAnswer answer = Send(*stream, 6);
  EXPECT_FALSE(answer.modes_restarted());
  ASSERT_EQ(answer.forecast().agents_size(), 2);
  for (int mode = 0; mode < 6; ++mode) {
    EXPECT_EQ(answer.forecast().agents(0).trajectories(mode).mode_id(),
              last.agents(0).trajectories(mode).mode_id());
  }
  stream->WritesDone();
  EXPECT_TRUE(stream->Finish().ok());
}

TEST_F(SessionServiceTest, ASessionWithoutFramesEndsUnavailableAfterItsIdleTimeout) {
  SessionOptions options;
  options.idle_timeout = absl::Milliseconds(200);
  Start(options);
  grpc::ClientContext context;
  std::unique_ptr<Stream> stream = OpenSession(&context);
  v1::SessionResponse response;
  EXPECT_FALSE(stream->Read(&response));
  const grpc::Status status = stream->Finish();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_NE(status.error_message().find("session_idle"), std::string::npos)
      << status.error_message();
}

TEST_F(SessionServiceTest, SessionsOverTheLimitAreRefusedAndCancelledOnesFreedAtOnce) {
  SessionOptions options;
  options.max_sessions = 1;
  Start(options);
  auto first_context = std::make_unique<grpc::ClientContext>();
  std::unique_ptr<Stream> first = OpenSession(first_context.get());
  {
    grpc::ClientContext context;
    std::unique_ptr<Stream> second = Connect(&context);
    second->Write(Open());
    v1::SessionResponse response;
    EXPECT_FALSE(second->Read(&response));
    const grpc::Status status = second->Finish();
    EXPECT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_NE(status.error_message().find("sessions.max_sessions"), std::string::npos);
    const auto& trailers = context.GetServerTrailingMetadata();
    EXPECT_EQ(trailers.count("retry-after-ms"), 1u);
  }
  EXPECT_EQ(sessions_->ActiveSessions(), 1);
  first_context->TryCancel();
  WaitUntil([&] { return sessions_->ActiveSessions() == 0; });
  EXPECT_EQ(Metric("hivt_sessions_active", {}), 0);
}

TEST_F(SessionServiceTest, DrainingAnswersTheFrameInFlightThenEndsUnavailable) {
  Start();
  grpc::ClientContext context;
  std::unique_ptr<Stream> stream = OpenSession(&context);
  predictor_.Close();
  ASSERT_TRUE(stream->Write(FrameRequest(0)));
  WaitUntil([&] { return predictor_.BatchesStarted() == 1; });
  sessions_->BeginDrain();
  predictor_.Open();
  v1::SessionResponse response;
  ASSERT_TRUE(stream->Read(&response));
  EXPECT_EQ(response.frame().timestamp_ns(), Frame(0).timestamp_ns());
  EXPECT_EQ(response.frame().status().code(), 0);
  EXPECT_FALSE(stream->Read(&response));
  const grpc::Status status = stream->Finish();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_NE(status.error_message().find("shutting_down"), std::string::npos);
}

}  // namespace
}  // namespace hivt::service

// The real hivt-server binary on 127.0.0.1:0, called through real stubs.
#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <limits>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <absl/synchronization/notification.h>
#include <absl/time/clock.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <signal.h>

#include "bundled_scenes.h"
#include "common/paths.h"
#include "geo/city_frame.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpc/reflection/v1alpha/reflection.grpc.pb.h"
#include "hivt/v1/prediction_service.grpc.pb.h"
#include "scene/scenario_csv.h"
#include "scene_request.h"
#include "support/forecast_checks.h"
#include "support/server_process.h"

namespace hivt {
namespace {

using testing::ServerProcess;

const std::filesystem::path kSceneDir =
    SourceDir() / "data/scenes/0a1e6f0a-1817-4a98-b02e-db8c9327d151";

v1::PredictRequest RealSceneRequest() {
  absl::StatusOr<scene::ScenarioFile> scenario = scene::ReadScenarioCsv(kSceneDir / "scenario.csv");
  EXPECT_TRUE(scenario.ok()) << scenario.status();
  absl::StatusOr<v1::Scene> scene = client::SceneFromScenario(*scenario, {});
  EXPECT_TRUE(scene.ok()) << scene.status();
  v1::PredictRequest request;
  *request.add_scenes() = *scene;
  return request;
}

// hivt-server on its embedded defaults (the bundled trained HiVT-64).
class ServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<std::unique_ptr<ServerProcess>> server = ServerProcess::Start(server_args_);
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = *std::move(server);
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(64 << 20);  // a 16-scene answer is ~6 MB
    channel_ = grpc::CreateCustomChannel(server_->grpc_address(),
                                         grpc::InsecureChannelCredentials(), args);
  }

  static void SetDeadline(grpc::ClientContext* context) {
    context->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  }

  std::string Metrics() { return testing::ScrapeMetrics(*server_); }
  void WaitForMetric(const std::string& series, double value) {
    testing::WaitForMetric(*server_, series, [value](double read) { return read >= value; });
  }

  std::vector<std::string> server_args_;
  std::unique_ptr<ServerProcess> server_;
  std::shared_ptr<grpc::Channel> channel_;
};

// The constant-velocity server: its answers follow the input exactly, where float32 HiVT moves
// with the input's last bits (a WGS84 round trip), so a comparison checks the server alone.
class ExactServerTest : public ServerTest {
 protected:
  ExactServerTest() { server_args_ = {"--predictor", "constant_velocity"}; }
};

TEST_F(ServerTest, PredictReturnsRankedFiniteForecastsForARealScene) {
  auto stub = v1::PredictionService::NewStub(channel_);
  const v1::PredictRequest request = RealSceneRequest();
  v1::PredictResponse response;
  grpc::ClientContext context;
  SetDeadline(&context);
  const grpc::Status status = stub->Predict(&context, request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_EQ(response.scenes_size(), 1);
  const v1::SceneForecast& forecast = response.scenes(0);
  EXPECT_EQ(forecast.scene_id(), "0a1e6f0a-1817-4a98-b02e-db8c9327d151");
  // The embedded defaults serve the bundled trained HiVT-64.
  EXPECT_EQ(response.model_name(), "hivt64-osm") << "AUTO without an HD map: the OSM model";
  EXPECT_TRUE(response.model_trained());
  ASSERT_GT(forecast.agents_size(), 0);
  // Trained: the first point lies within a few metres of the agent's last position.
  testing::ExpectRankedFiniteForecasts(request.scenes(0), forecast, 6, 60, 5.0);
  EXPECT_EQ(forecast.agents_size() + forecast.not_forecast_track_ids_size(),
            request.scenes(0).agents_size());
}

TEST_F(ServerTest, HealthIsServingForTheServerAndThePredictionService) {
  auto stub = grpc::health::v1::Health::NewStub(channel_);
  for (const char* service : {"", "hivt.v1.PredictionService"}) {
    grpc::health::v1::HealthCheckRequest request;
    request.set_service(service);
    grpc::health::v1::HealthCheckResponse response;
    grpc::ClientContext context;
    SetDeadline(&context);
    const grpc::Status status = stub->Check(&context, request, &response);
    ASSERT_TRUE(status.ok()) << "'" << service << "': " << status.error_message();
    EXPECT_EQ(response.status(), grpc::health::v1::HealthCheckResponse::SERVING) << service;
  }
}

TEST_F(ServerTest, ReflectionListsTheServices) {
  auto stub = grpc::reflection::v1alpha::ServerReflection::NewStub(channel_);
  grpc::ClientContext context;
  SetDeadline(&context);
  auto stream = stub->ServerReflectionInfo(&context);
  grpc::reflection::v1alpha::ServerReflectionRequest request;
  request.set_list_services("");
  ASSERT_TRUE(stream->Write(request));
  stream->WritesDone();
  grpc::reflection::v1alpha::ServerReflectionResponse response;
  ASSERT_TRUE(stream->Read(&response));
  std::set<std::string> names;
  for (const auto& service : response.list_services_response().service()) {
    names.insert(service.name());
  }
  EXPECT_TRUE(stream->Finish().ok());
  for (const char* expected : {"hivt.v1.PredictionService", "hivt.v1.ModelService",
                               "hivt.v1.MapService", "grpc.health.v1.Health"}) {
    EXPECT_EQ(names.count(expected), 1u) << expected << " not listed";
  }
}

TEST_F(ServerTest, InvalidInputIsInvalidArgumentNamingTheField) {
  auto stub = v1::PredictionService::NewStub(channel_);
  v1::PredictRequest request = RealSceneRequest();
  int agent = 0;
  while (!request.scenes(0).agents(agent).states(49).valid()) ++agent;
  request.mutable_scenes(0)->mutable_agents(agent)->mutable_states(49)->set_y(
      std::numeric_limits<double>::quiet_NaN());
  const std::string field = "scenes[0].agents[" + std::to_string(agent) + "].states[49].y";
  v1::PredictResponse response;
  grpc::ClientContext context;
  SetDeadline(&context);
  const grpc::Status status = stub->Predict(&context, request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find(field + ": not finite"), std::string::npos)
      << status.error_message();
}

// The real scene in WGS84, as a caller converts it: positions through CityFrame, headings and
// velocities from the city grid to true east/north with the grid factors at each state.
v1::PredictRequest ToWgs84(v1::PredictRequest request, geo::CityFrame& frame) {
  v1::Scene& scene = *request.mutable_scenes(0);
  scene.set_frame(v1::COORDINATE_FRAME_WGS84);
  for (v1::Agent& agent : *scene.mutable_agents()) {
    for (v1::AgentState& state : *agent.mutable_states()) {
      if (!state.valid()) continue;
      const geo::LonLat wgs84 = *frame.ToWgs84(geo::CityPoint{state.x(), state.y()});
      std::vector<geo::CityPoint> city(1);
      std::vector<geo::GridFactors> factors(1);
      EXPECT_TRUE(frame.ToCity({wgs84}, absl::MakeSpan(city), absl::MakeSpan(factors)).ok());
      const double turn_rad = -factors[0].convergence_rad;
      if (state.has_heading_rad()) state.set_heading_rad(state.heading_rad() + turn_rad);
      const double vx = state.velocity_x_mps(), vy = state.velocity_y_mps();
      if (state.has_velocity_x_mps()) {
        state.set_velocity_x_mps((std::cos(turn_rad) * vx - std::sin(turn_rad) * vy) /
                                 factors[0].scale);
      }
      if (state.has_velocity_y_mps()) {
        state.set_velocity_y_mps((std::sin(turn_rad) * vx + std::cos(turn_rad) * vy) /
                                 factors[0].scale);
      }
      state.set_x(wgs84.lon_deg);
      state.set_y(wgs84.lat_deg);
    }
  }
  return request;
}

TEST_F(ExactServerTest, Wgs84ScenesAreAnsweredInWgs84) {
  auto stub = v1::PredictionService::NewStub(channel_);
  absl::StatusOr<std::unique_ptr<geo::CityFrame>> frame = geo::CityFrame::Create("ATX");
  ASSERT_TRUE(frame.ok()) << frame.status();
  const v1::PredictRequest city_request = RealSceneRequest();
  ASSERT_EQ(city_request.scenes(0).city(), v1::CITY_AUSTIN);
  const v1::PredictRequest wgs84_request = ToWgs84(city_request, **frame);
  auto predict = [&](const v1::PredictRequest& request, v1::PredictResponse* response) {
    grpc::ClientContext context;
    SetDeadline(&context);
    return stub->Predict(&context, request, response);
  };
  v1::PredictResponse city_response;
  v1::PredictResponse response;
  const grpc::Status city_status = predict(city_request, &city_response);
  ASSERT_TRUE(city_status.ok()) << city_status.error_message();
  const grpc::Status status = predict(wgs84_request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_EQ(response.scenes_size(), 1);
  const v1::SceneForecast& forecast = response.scenes(0);
  const v1::SceneForecast& city_forecast = city_response.scenes(0);
  ASSERT_GT(forecast.agents_size(), 0);
  ASSERT_EQ(forecast.agents_size(), city_forecast.agents_size());
  std::map<std::string, const v1::Agent*> inputs;
  for (const v1::Agent& agent : wgs84_request.scenes(0).agents()) inputs[agent.track_id()] = &agent;
  for (int a = 0; a < forecast.agents_size(); ++a) {
    const v1::AgentForecast& agent = forecast.agents(a);
    const v1::AgentForecast& city_agent = city_forecast.agents(a);
    ASSERT_EQ(agent.track_id(), city_agent.track_id());
    // In WGS84 near the agent: the first point within a few metres of its position now.
    const v1::AgentState& now = inputs.at(agent.track_id())->states().rbegin()[0];
    const v1::TrajectoryPoint& first = agent.trajectories(0).points(0);
    const double east_m = (first.x() - now.x()) * 111'320.0 * std::cos(now.y() * M_PI / 180.0);
    const double north_m = (first.y() - now.y()) * 110'860.0;
    EXPECT_LT(std::hypot(east_m, north_m), 5.0) << agent.track_id();
    // The city-frame answer, converted: points, the heading (true east) and scales (ground m).
    std::vector<geo::CityPoint> now_city(1);
    std::vector<geo::GridFactors> factors(1);
    ASSERT_TRUE((*frame)
                    ->ToCity({geo::LonLat{now.x(), now.y()}}, absl::MakeSpan(now_city),
                             absl::MakeSpan(factors))
                    .ok());
    EXPECT_NEAR(std::remainder(
                    agent.heading_rad() - (city_agent.heading_rad() - factors[0].convergence_rad),
                    2 * M_PI),
                0.0, 1e-6)
        << agent.track_id();
    ASSERT_EQ(agent.trajectories_size(), city_agent.trajectories_size());
    for (int k = 0; k < agent.trajectories_size(); ++k) {
      const v1::Trajectory& trajectory = agent.trajectories(k);
      const v1::Trajectory& city_trajectory = city_agent.trajectories(k);
      EXPECT_NEAR(trajectory.probability(), city_trajectory.probability(), 1e-12);
      ASSERT_EQ(trajectory.points_size(), city_trajectory.points_size());
      for (int p = 0; p < trajectory.points_size(); ++p) {
        const v1::TrajectoryPoint& point = trajectory.points(p);
        const v1::TrajectoryPoint& city_point = city_trajectory.points(p);
        const geo::LonLat expected =
            *(*frame)->ToWgs84(geo::CityPoint{city_point.x(), city_point.y()});
        ASSERT_NEAR(point.x(), expected.lon_deg, 1e-7) << agent.track_id() << " " << k << " " << p;
        ASSERT_NEAR(point.y(), expected.lat_deg, 1e-7) << agent.track_id() << " " << k << " " << p;
        EXPECT_NEAR(point.scale_lateral_m(), city_point.scale_lateral_m() / factors[0].scale, 1e-6);
      }
    }
  }
  // A latitude out of range is the caller's error, named by field.
  v1::PredictRequest bad = wgs84_request;
  int agent = 0;
  while (!bad.scenes(0).agents(agent).states(49).valid()) ++agent;
  bad.mutable_scenes(0)->mutable_agents(agent)->mutable_states(49)->set_y(91.0);
  v1::PredictResponse bad_response;
  const grpc::Status bad_status = predict(bad, &bad_response);
  EXPECT_EQ(bad_status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  const std::string field = "scenes[0].agents[" + std::to_string(agent) + "].states[49].y";
  EXPECT_NE(bad_status.error_message().find(field + ": latitude 91 outside [-90, 90]"),
            std::string::npos)
      << bad_status.error_message();
}

TEST_F(ServerTest, MetricsCountRequestsByMethodAndCode) {
  auto stub = v1::PredictionService::NewStub(channel_);
  for (int i = 0; i < 3; ++i) {
    v1::PredictResponse response;
    grpc::ClientContext context;
    SetDeadline(&context);
    ASSERT_TRUE(stub->Predict(&context, RealSceneRequest(), &response).ok());
  }
  v1::PredictRequest empty;
  v1::PredictResponse response;
  grpc::ClientContext context;
  SetDeadline(&context);
  ASSERT_EQ(stub->Predict(&context, empty, &response).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);

  // A call is counted once it is done, which may be a moment after its client has the status.
  WaitForMetric(R"(hivt_request_duration_seconds_count{method="Predict"})", 4.0);
  absl::StatusOr<std::string> metrics = testing::HttpGet(server_->metrics_address(), "/metrics");
  ASSERT_TRUE(metrics.ok()) << metrics.status();
  auto value_of = [&](const std::string& series) { return testing::MetricValue(*metrics, series); };
  EXPECT_EQ(value_of(R"(hivt_requests_total{code="OK",method="Predict"})"), 3.0) << *metrics;
  EXPECT_EQ(value_of(R"(hivt_requests_total{code="INVALID_ARGUMENT",method="Predict"})"), 1.0);
  EXPECT_EQ(value_of(R"(hivt_request_failures_total{reason="invalid_request"})"), 1.0);
  EXPECT_EQ(value_of(R"(hivt_request_duration_seconds_count{method="Predict"})"), 4.0);
  EXPECT_EQ(value_of("hivt_request_scenes_count"), 3.0);
}

// On constant velocity: the drain is what is checked, and 4 x 15 HiVT scenes in flight can
// outlast the 10 s drain timeout on a loaded ASan build.
TEST_F(ExactServerTest, SigtermFinishesInFlightCallsAndExitsZero) {
  // Callers keep heavy requests in flight; SIGTERM arrives after the first answer. Every call
  // sent before the signal completes OK or is turned away with UNAVAILABLE (one sent after it may
  // also be cancelled by gRPC's shutdown), at least one call that was running when the signal
  // came completes OK, and the server exits 0.
  v1::PredictRequest heavy;
  for (int i = 0; i < 15; ++i) *heavy.add_scenes() = RealSceneRequest().scenes(0);
  std::atomic<bool> first_answer{false};
  std::atomic<int64_t> signal_at_ns{std::numeric_limits<int64_t>::max()};
  std::atomic<int> in_flight_completed{0};
  std::atomic<int> unexpected{0};
  std::atomic<int> callers_done{0};
  auto now_ns = [] {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
  };
  std::vector<std::thread> callers;
  for (int c = 0; c < 4; ++c) {
    callers.emplace_back([&] {
      auto stub = v1::PredictionService::NewStub(channel_);
      for (int i = 0; i < 200; ++i) {
        const int64_t started = now_ns();
        v1::PredictResponse response;
        grpc::ClientContext context;
        SetDeadline(&context);
        const grpc::Status status = stub->Predict(&context, heavy, &response);
        if (status.ok()) {
          first_answer = true;
          if (started < signal_at_ns.load()) {
            if (now_ns() > signal_at_ns.load()) ++in_flight_completed;
          }
        } else if (status.error_code() == grpc::StatusCode::UNAVAILABLE) {
          break;  // turned away: the server is going
        } else if (status.error_code() == grpc::StatusCode::CANCELLED &&
                   started >= signal_at_ns.load()) {
          break;  // sent while gRPC was shutting down: cancelled by it, never accepted
        } else {
          ADD_FAILURE() << "status " << status.error_code() << ": " << status.error_message()
                        << (started < signal_at_ns.load() ? " (sent before SIGTERM)" : "");
          ++unexpected;
          break;
        }
      }
      ++callers_done;
    });
  }
  while (!first_answer && callers_done < 4) std::this_thread::yield();
  EXPECT_TRUE(first_answer) << "no call succeeded before the signal";
  signal_at_ns = now_ns();
  const int exit_code = server_->SignalAndWait(SIGTERM);
  for (std::thread& caller : callers) caller.join();
  EXPECT_EQ(exit_code, 0);
  EXPECT_EQ(unexpected.load(), 0) << "a call failed with something other than UNAVAILABLE";
  EXPECT_GE(in_flight_completed.load(), 1) << "no call in flight at SIGTERM completed";
}

// Request bytes that are no PredictRequest reach the handler, which answers INVALID_ARGUMENT
// with a reason and counts them (gRPC's own decoding would answer without a message, uncounted).
TEST_F(ExactServerTest, UndecodableRequestBytesAreInvalidArgumentAndCounted) {
  grpc::GenericStub stub(channel_);
  const std::string valid = RealSceneRequest().SerializeAsString();
  const std::vector<std::string> undecodable = {
      std::string("\xff\xff\xff\xff\xff\xff", 6), valid.substr(0, valid.size() / 3),
      std::string("\x00\x01", 2), std::string(10000, '\x0b'),
      std::string("\x0a\x04\x0a\x02\xff\xfe", 6)};
  for (const std::string& bytes : undecodable) {
    grpc::Slice slice(bytes);
    grpc::ByteBuffer request(&slice, 1);
    grpc::ByteBuffer response;
    grpc::ClientContext context;
    SetDeadline(&context);
    absl::Notification done;
    grpc::Status status;
    stub.UnaryCall(&context, "/hivt.v1.PredictionService/Predict", grpc::StubOptions(), &request,
                   &response, [&](grpc::Status got) {
                     status = std::move(got);
                     done.Notify();
                   });
    ASSERT_TRUE(done.WaitForNotificationWithTimeout(absl::Seconds(60)));
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
    EXPECT_EQ(status.error_message().rfind("invalid_request: request: ", 0), 0u)
        << status.error_message();
  }
  const std::string series = R"(hivt_requests_total{code="INVALID_ARGUMENT",method="Predict"})";
  WaitForMetric(series, undecodable.size());
  const std::string metrics = Metrics();
  EXPECT_EQ(testing::MetricValue(metrics, series), static_cast<double>(undecodable.size()))
      << metrics;
  EXPECT_EQ(
      testing::MetricValue(metrics, R"(hivt_request_failures_total{reason="invalid_request"})"),
      static_cast<double>(undecodable.size()));
}

// The largest bundled scene, without a map, `scenes` times; only the focal agent is answered
// (a small answer), though the model runs over every agent.
v1::PredictRequest HeavyRequest(int scenes) {
  v1::Scene scene = BundledSceneWithoutMap("3bffdcff-c3a7-38b6-a0f2-64196d130958_s000");
  scene.set_predict_agents(v1::AGENT_SELECTION_FOCAL);
  v1::PredictRequest request;
  for (int i = 0; i < scenes; ++i) *request.add_scenes() = scene;
  return request;
}

// One asynchronous Predict; `done` is notified with its status.
struct AsyncCall {
  grpc::ClientContext context;
  v1::PredictResponse response;
  grpc::Status status;
  absl::Notification done;
};

// hivt-server (the bundled HiVT-64) with a drain of `drain_timeout_s` and one batch at a time.
class DrainServerTest : public ServerTest {
 protected:
  explicit DrainServerTest(double drain_timeout_s, const std::string& predictor = "hivt") {
    const std::string path = ::testing::TempDir() + "/drain_" +
                             ::testing::UnitTest::GetInstance()->current_test_info()->name() +
                             ".yaml";
    std::ofstream(path) << "server:\n  drain_timeout_s: " << drain_timeout_s
                        << "\nbatching:\n  workers: 1\n  max_batch_scenes: 8\n";
    server_args_ = {"--config", path, "--predictor", predictor};
  }

  void StartCall(const v1::PredictRequest& request, AsyncCall* call) {
    if (stub_ == nullptr) stub_ = v1::PredictionService::NewStub(channel_);
    SetDeadline(&call->context);
    stub_->async()->Predict(&call->context, &request, &call->response, [call](grpc::Status status) {
      call->status = std::move(status);
      call->done.Notify();
    });
  }

  // Polls grpc.health.v1 until the server stops reporting SERVING (it has begun its drain).
  void WaitUntilNotServing() {
    auto health = grpc::health::v1::Health::NewStub(channel_);
    const absl::Time give_up = absl::Now() + absl::Seconds(60);
    while (absl::Now() < give_up) {
      grpc::health::v1::HealthCheckResponse response;
      grpc::ClientContext context;
      SetDeadline(&context);
      const grpc::Status status = health->Check(&context, {}, &response);
      if (!status.ok() || response.status() != grpc::health::v1::HealthCheckResponse::SERVING) {
        return;
      }
      std::this_thread::yield();
    }
    ADD_FAILURE() << "still SERVING a minute after the signal";
  }

  // Four calls of 8 heavy scenes, returned once work is queued behind the running batch.
  std::vector<std::unique_ptr<AsyncCall>> StartCallsQueuedBehindABatch() {
    const v1::PredictRequest request = HeavyRequest(8);
    std::vector<std::unique_ptr<AsyncCall>> calls;
    for (int i = 0; i < 4; ++i) {
      calls.push_back(std::make_unique<AsyncCall>());
      StartCall(request, calls.back().get());
    }
    const std::string queued = R"(hivt_queued_scenes{device="cpu",model="hivt64-hd"})";
    WaitForMetric(queued, 1.0);
    EXPECT_GE(testing::MetricValue(Metrics(), queued), 1.0) << Metrics();
    return calls;
  }

  std::unique_ptr<v1::PredictionService::Stub> stub_;
};

class ShortDrainServerTest : public DrainServerTest {
 protected:
  ShortDrainServerTest() : DrainServerTest(kDrainTimeoutS) {}
  static constexpr double kDrainTimeoutS = 2.0;
};

// HiVT batches of the largest bundled scene outlast a 2 s drain: what is still queued or running
// at the deadline is answered UNAVAILABLE, nothing is left unanswered or CANCELLED, and the
// process exits at the deadline (code 3: work was cut) instead of waiting for the batch.
TEST_F(ShortDrainServerTest, AtTheDrainDeadlineOutstandingCallsGetUnavailableAndTheServerExits) {
  std::vector<std::unique_ptr<AsyncCall>> calls = StartCallsQueuedBehindABatch();
  const absl::Time signalled = absl::Now();
  ASSERT_EQ(kill(server_->pid(), SIGTERM), 0);
  const int exit_code = server_->SignalAndWait(0);
  const absl::Duration drain = absl::Now() - signalled;
  int unavailable = 0;
  for (auto& call : calls) {
    ASSERT_TRUE(call->done.WaitForNotificationWithTimeout(absl::Seconds(60)));
    if (call->status.ok()) continue;
    EXPECT_EQ(call->status.error_code(), grpc::StatusCode::UNAVAILABLE)
        << call->status.error_message();
    EXPECT_NE(call->status.error_message().find("shutting_down"), std::string::npos)
        << call->status.error_message();
    ++unavailable;
  }
  EXPECT_GE(unavailable, 1) << "every call finished inside the drain: the deadline was not reached";
  EXPECT_EQ(exit_code, 3);
  EXPECT_LT(drain, absl::Seconds(kDrainTimeoutS + 2.0)) << "the drain overran drain_timeout_s";
}

// While a long drain waits on a batch, a second SIGTERM ends the process at once, code 3.
class LongDrainServerTest : public DrainServerTest {
 protected:
  LongDrainServerTest() : DrainServerTest(60.0) {}
};

TEST_F(LongDrainServerTest, ASecondSignalEndsTheDrainAtOnce) {
  std::vector<std::unique_ptr<AsyncCall>> calls = StartCallsQueuedBehindABatch();
  ASSERT_EQ(kill(server_->pid(), SIGTERM), 0);
  WaitUntilNotServing();
  const absl::Time second = absl::Now();
  const int exit_code = server_->SignalAndWait(SIGTERM);
  EXPECT_EQ(exit_code, 3);
  EXPECT_LT(absl::Now() - second, absl::Seconds(5)) << "the second signal did not end the drain";
  for (auto& call : calls) {
    ASSERT_TRUE(call->done.WaitForNotificationWithTimeout(absl::Seconds(60)));
  }
}

// In the grace window after SIGTERM (a tenth of the drain, here 1 s) handlers still take calls
// and answer them UNAVAILABLE, so their callers go to another replica.
class GraceWindowServerTest : public DrainServerTest {
 protected:
  GraceWindowServerTest() : DrainServerTest(10.0, "constant_velocity") {}
};

TEST_F(GraceWindowServerTest, ACallArrivingInTheGraceWindowGetsUnavailable) {
  {
    AsyncCall warm;  // the connection is up before the signal
    StartCall(RealSceneRequest(), &warm);
    ASSERT_TRUE(warm.done.WaitForNotificationWithTimeout(absl::Seconds(60)));
    ASSERT_TRUE(warm.status.ok()) << warm.status.error_message();
  }
  ASSERT_EQ(kill(server_->pid(), SIGTERM), 0);
  WaitUntilNotServing();
  AsyncCall late;
  const v1::PredictRequest request = RealSceneRequest();
  StartCall(request, &late);
  ASSERT_TRUE(late.done.WaitForNotificationWithTimeout(absl::Seconds(60)));
  EXPECT_EQ(late.status.error_code(), grpc::StatusCode::UNAVAILABLE) << late.status.error_message();
  EXPECT_NE(late.status.error_message().find("shutting_down"), std::string::npos)
      << late.status.error_message();
  EXPECT_EQ(server_->SignalAndWait(0), 0);
}

}  // namespace
}  // namespace hivt

// The real hivt-server binary on 127.0.0.1:0, called through real stubs.
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <regex>
#include <set>
#include <thread>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <signal.h>

#include "common/paths.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpc/reflection/v1alpha/reflection.grpc.pb.h"
#include "hivt/v1/prediction_service.grpc.pb.h"
#include "scene/scenario_csv.h"
#include "scene_request.h"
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

class ServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<std::unique_ptr<ServerProcess>> server = ServerProcess::Start();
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

  std::unique_ptr<ServerProcess> server_;
  std::shared_ptr<grpc::Channel> channel_;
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
  EXPECT_EQ(response.model_name(), "constant-velocity");
  ASSERT_GT(forecast.agents_size(), 0);
  std::map<std::string, const v1::Agent*> inputs;
  for (const v1::Agent& agent : request.scenes(0).agents()) inputs[agent.track_id()] = &agent;
  for (const v1::AgentForecast& agent : forecast.agents()) {
    ASSERT_EQ(agent.trajectories_size(), 6) << agent.track_id();
    double total = 0.0;
    for (int r = 0; r < agent.trajectories_size(); ++r) {
      const v1::Trajectory& trajectory = agent.trajectories(r);
      total += trajectory.probability();
      if (r > 0) {
        EXPECT_LE(trajectory.probability(), agent.trajectories(r - 1).probability());
      }
      ASSERT_EQ(trajectory.points_size(), 60);
      for (const v1::TrajectoryPoint& point : trajectory.points()) {
        ASSERT_TRUE(std::isfinite(point.x()) && std::isfinite(point.y()));
      }
    }
    EXPECT_NEAR(total, 1.0, 1e-9) << agent.track_id();
    // The first point lies within a few metres of the agent's last position (city frame).
    const v1::AgentState& now = inputs.at(agent.track_id())->states().rbegin()[0];
    const v1::TrajectoryPoint& first = agent.trajectories(0).points(0);
    EXPECT_LT(std::hypot(first.x() - now.x(), first.y() - now.y()), 5.0) << agent.track_id();
  }
  EXPECT_EQ(forecast.agents_size() + forecast.not_forecast_track_ids_size(),
            request.scenes(0).agents_size());
}

TEST_F(ServerTest, HealthIsServing) {
  auto stub = grpc::health::v1::Health::NewStub(channel_);
  grpc::health::v1::HealthCheckResponse response;
  grpc::ClientContext context;
  SetDeadline(&context);
  ASSERT_TRUE(stub->Check(&context, {}, &response).ok());
  EXPECT_EQ(response.status(), grpc::health::v1::HealthCheckResponse::SERVING);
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

TEST_F(ServerTest, WgsFramesAreUnimplementedForNow) {
  auto stub = v1::PredictionService::NewStub(channel_);
  v1::PredictRequest request = RealSceneRequest();
  request.mutable_scenes(0)->set_frame(v1::COORDINATE_FRAME_WGS84);
  v1::PredictResponse response;
  grpc::ClientContext context;
  SetDeadline(&context);
  EXPECT_EQ(stub->Predict(&context, request, &response).error_code(),
            grpc::StatusCode::UNIMPLEMENTED);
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

  absl::StatusOr<std::string> metrics = testing::HttpGet(server_->metrics_address(), "/metrics");
  ASSERT_TRUE(metrics.ok()) << metrics.status();
  auto value_of = [&](const std::string& series) {
    std::smatch match;
    const std::regex pattern(std::regex_replace(series, std::regex(R"([{}])"), R"(\$&)") +
                             R"( (\S+))");
    return std::regex_search(*metrics, match, pattern) ? std::stod(match[1]) : -1.0;
  };
  EXPECT_EQ(value_of(R"(hivt_requests_total{code="OK",method="Predict"})"), 3.0) << *metrics;
  EXPECT_EQ(value_of(R"(hivt_requests_total{code="INVALID_ARGUMENT",method="Predict"})"), 1.0);
  EXPECT_EQ(value_of(R"(hivt_request_failures_total{reason="invalid_request"})"), 1.0);
  EXPECT_EQ(value_of(R"(hivt_request_duration_seconds_count{method="Predict"})"), 4.0);
  EXPECT_EQ(value_of("hivt_request_scenes_count"), 3.0);
}

TEST_F(ServerTest, SigtermFinishesInFlightCallsAndExitsZero) {
  // Callers keep heavy requests in flight; SIGTERM arrives after the first answer. Every call
  // either completes OK or is turned away with UNAVAILABLE, at least one call that was running
  // when the signal came completes OK, and the server exits 0.
  v1::PredictRequest heavy;
  for (int i = 0; i < 16; ++i) *heavy.add_scenes() = RealSceneRequest().scenes(0);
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
        } else {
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

}  // namespace
}  // namespace hivt

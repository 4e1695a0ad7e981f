// The real hivt-server serving the bundled HiVT-64 model directories (one per map source) with a
// real Argoverse 2 scene and its HD map, through a real stub.
#include <cmath>
#include <fstream>
#include <map>
#include <string>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "common/paths.h"
#include "hivt/v1/prediction_service.grpc.pb.h"
#include "scene/scenario_csv.h"
#include "scene/scene_dir.h"
#include "scene_request.h"
#include "support/forecast_checks.h"
#include "support/server_process.h"

namespace hivt {
namespace {

const std::filesystem::path kSceneDir =
    SourceDir() / "data/scenes/0a1e6f0a-1817-4a98-b02e-db8c9327d151";

class HivtServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::filesystem::path models = SourceDir() / "models";
    const std::filesystem::path config =
        std::filesystem::path(::testing::TempDir()) /
        (std::string("hivt_server_") +
         ::testing::UnitTest::GetInstance()->current_test_info()->name() + ".yaml");
    std::ofstream(config) << "predictor:\n"
                             "  kind: hivt\n"
                             "  models:\n"
                             "    hd: \""
                          << (models / "hivt64-hd").string() << "\"\n    osm: \""
                          << (models / "hivt64-osm").string() << "\"\n    none: \""
                          << (models / "hivt64-nomap").string()
                          << "\"\n"
                             "maps:\n"
                             "  hd_map_dir: \""
                          << kSceneDir.string() << "\"\n";
    absl::StatusOr<std::unique_ptr<testing::ServerProcess>> server =
        testing::ServerProcess::Start({"--config", config.string()});
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = *std::move(server);
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(64 << 20);
    stub_ = v1::PredictionService::NewStub(grpc::CreateCustomChannel(
        server_->grpc_address(), grpc::InsecureChannelCredentials(), args));
  }

  v1::PredictRequest Request(v1::MapSource source, bool inline_map) {
    absl::StatusOr<scene::ScenarioFile> scenario =
        scene::ReadScenarioCsv(kSceneDir / "scenario.csv");
    EXPECT_TRUE(scenario.ok()) << scenario.status();
    client::SceneRequestOptions options;
    options.map_source = source;
    if (inline_map) options.map_json = scene::FindHdMapFile(kSceneDir).value();
    absl::StatusOr<v1::Scene> scene = client::SceneFromScenario(*scenario, options);
    EXPECT_TRUE(scene.ok()) << scene.status();
    v1::PredictRequest request;
    *request.add_scenes() = *scene;
    return request;
  }

  grpc::Status Call(const v1::PredictRequest& request, v1::PredictResponse* response) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
    return stub_->Predict(&context, request, response);
  }

  std::unique_ptr<testing::ServerProcess> server_;
  std::unique_ptr<v1::PredictionService::Stub> stub_;
};

TEST_F(HivtServerTest, ForecastsARealSceneWithItsInlineHdMap) {
  const v1::PredictRequest request = Request(v1::MAP_SOURCE_HD, /*inline_map=*/true);
  v1::PredictResponse response;
  const grpc::Status status = Call(request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(response.model_name(), "hivt64-hd");
  EXPECT_TRUE(response.model_trained());
  const v1::SceneForecast& forecast = response.scenes(0);
  EXPECT_EQ(forecast.map_source_used(), v1::MAP_SOURCE_HD);
  EXPECT_FALSE(forecast.fallback());
  EXPECT_EQ(forecast.model().name(), "hivt64-hd");
  EXPECT_EQ(forecast.model().version(), "1");
  ASSERT_GT(forecast.agents_size(), 10);
  testing::ExpectRankedFiniteForecasts(request.scenes(0), forecast, 6, 60, 10.0);
  EXPECT_GT(forecast.timings().model_seconds(), 0.0);
  // The Prometheus exposer serves beside libtorch (its threads need room for static TLS).
  absl::StatusOr<std::string> metrics = testing::HttpGet(server_->metrics_address(), "/metrics");
  ASSERT_TRUE(metrics.ok()) << metrics.status();
  EXPECT_NE(metrics->find(R"(hivt_stage_duration_seconds_count{stage="forward"} 1)"),
            std::string::npos)
      << *metrics;
}

TEST_F(HivtServerTest, UsesThePreloadedMapByLogIdAndRunsWithoutMap) {
  v1::PredictRequest request = Request(v1::MAP_SOURCE_HD, /*inline_map=*/false);
  request.mutable_scenes(0)->mutable_hd_map()->set_log_map_id(
      "0a1e6f0a-1817-4a98-b02e-db8c9327d151");
  v1::PredictResponse by_id;
  ASSERT_TRUE(Call(request, &by_id).ok());
  EXPECT_EQ(by_id.scenes(0).map_source_used(), v1::MAP_SOURCE_HD);

  v1::PredictResponse no_map;
  ASSERT_TRUE(Call(Request(v1::MAP_SOURCE_NONE, false), &no_map).ok());
  EXPECT_EQ(no_map.scenes(0).map_source_used(), v1::MAP_SOURCE_NONE);
  EXPECT_FALSE(no_map.scenes(0).fallback());
}

// One request, two map sources: each scene is answered by the model of its map source, the
// response names the model of scenes[0], and GetModelInfo lists every model with its sources.
TEST_F(HivtServerTest, EachSceneNamesTheModelOfItsMapSource) {
  v1::PredictRequest request = Request(v1::MAP_SOURCE_NONE, /*inline_map=*/false);
  *request.add_scenes() = Request(v1::MAP_SOURCE_HD, /*inline_map=*/true).scenes(0);
  v1::PredictResponse response;
  const grpc::Status status = Call(request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_EQ(response.scenes_size(), 2);
  EXPECT_EQ(response.scenes(0).model().name(), "hivt64-nomap");
  EXPECT_EQ(response.scenes(1).model().name(), "hivt64-hd");
  EXPECT_EQ(response.model_name(), "hivt64-nomap") << "the model of scenes[0]";
  EXPECT_TRUE(response.model_trained());

  auto models = v1::ModelService::NewStub(
      grpc::CreateChannel(server_->grpc_address(), grpc::InsecureChannelCredentials()));
  grpc::ClientContext context;
  v1::GetModelInfoResponse info;
  ASSERT_TRUE(models->GetModelInfo(&context, v1::GetModelInfoRequest(), &info).ok());
  std::map<std::string, std::vector<int>> sources;
  for (const v1::ModelInfo& model : info.models()) {
    std::vector<int>& listed = sources[model.name()];
    for (const int source : model.map_sources()) listed.push_back(source);
  }
  EXPECT_EQ(sources["hivt64-hd"], (std::vector<int>{v1::MAP_SOURCE_HD, v1::MAP_SOURCE_LANELET2}))
      << "Lanelet2 lanes are served by the hd model unless predictor.models.lanelet2 names one";
  EXPECT_EQ(sources["hivt64-osm"], std::vector<int>{v1::MAP_SOURCE_OSM});
  EXPECT_EQ(sources["hivt64-nomap"], std::vector<int>{v1::MAP_SOURCE_NONE});
  ASSERT_TRUE(sources.count("constant-velocity")) << "it answers model failures";
  EXPECT_TRUE(sources["constant-velocity"].empty());
  EXPECT_EQ(info.models(0).name(), "hivt64-hd");
  EXPECT_TRUE(info.models(0).is_default());
}

TEST_F(HivtServerTest, FlagsTheFallbackWhenTheRequestedHdMapIsMissing) {
  v1::PredictRequest request = Request(v1::MAP_SOURCE_HD, /*inline_map=*/false);
  request.mutable_scenes(0)->mutable_hd_map()->set_log_map_id("unknown-log");
  v1::PredictResponse response;
  ASSERT_TRUE(Call(request, &response).ok());
  // The next in the chain: the bundled OSM region of the scene's city (the config lists none).
  EXPECT_EQ(response.scenes(0).map_source_used(), v1::MAP_SOURCE_OSM);
  EXPECT_TRUE(response.scenes(0).fallback());
  EXPECT_NE(response.scenes(0).fallback_reason().find("unknown-log"), std::string::npos)
      << response.scenes(0).fallback_reason();
}

TEST_F(HivtServerTest, AnInlineMapThatDoesNotParseIsInvalidArgument) {
  v1::PredictRequest request = Request(v1::MAP_SOURCE_HD, /*inline_map=*/false);
  request.mutable_scenes(0)->mutable_hd_map()->set_av2_map_json("{\"lane_segments\": [");
  v1::PredictResponse response;
  EXPECT_EQ(Call(request, &response).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

// An error that quotes the caller's input quotes a bounded part of it: an 8 MB bad token would
// otherwise become an 8 MB grpc-message, over a default client's metadata limit, and the caller
// would see RESOURCE_EXHAUSTED instead of INVALID_ARGUMENT.
TEST_F(HivtServerTest, AnUnboundedBadTokenInAnInlineMapGivesABoundedMessage) {
  v1::PredictRequest request = Request(v1::MAP_SOURCE_HD, /*inline_map=*/false);
  request.mutable_scenes(0)->mutable_hd_map()->set_av2_map_json("{\"lane_segments\": " +
                                                                std::string(8 << 20, 't'));
  v1::PredictResponse response;
  const grpc::Status status = Call(request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
  EXPECT_LE(status.error_message().size(), 512u + 3u);
  EXPECT_EQ(status.error_message().rfind("invalid_map: ", 0), 0u) << status.error_message();
}

}  // namespace
}  // namespace hivt

// OSM regions in the real hivt-server: MapService reports and loads them, grpc.health.v1 has a
// service per city, a broken file fails only its own city, and (with the HiVT fixture weights)
// Predict with map source OSM runs on the real Pittsburgh OpenStreetMap extract.
#include <algorithm>
#include <cmath>
#include <fstream>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "common/paths.h"
#include "geo/city_frame.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "hivt/v1/prediction_service.grpc.pb.h"
#include "scene/scenario_csv.h"
#include "scene_request.h"
#include "support/forecast_checks.h"
#include "support/server_process.h"

namespace hivt {
namespace {

namespace fs = std::filesystem;

const fs::path kPittsburghOsm = SourceDir() / "data/osm/pit_bloomfield.navmap.osm";
const fs::path kPittsburghScene =
    SourceDir() / "data/scenes/3bffdcff-c3a7-38b6-a0f2-64196d130958_s000";

constexpr char kConstantVelocity[] = "predictor:\n  kind: constant_velocity\n";

std::string TestName() { return ::testing::UnitTest::GetInstance()->current_test_info()->name(); }

// A file that is not OSM at all: its region must fail with a reason, the others stay up.
fs::path WriteBrokenOsm() {
  fs::path path = fs::path(::testing::TempDir()) / (TestName() + "_broken.osm");
  std::ofstream(path) << "this is not an OpenStreetMap file\n";
  return path;
}

class OsmServerTest : public ::testing::Test {
 protected:
  // `predictor_yaml` is the predictor: section (kConstantVelocity: the map-free baseline).
  void StartWith(const std::string& predictor_yaml, bool preload) {
    const fs::path config = fs::path(::testing::TempDir()) / ("osm_server_" + TestName() + ".yaml");
    std::ofstream(config) << predictor_yaml << "maps:\n  osm:\n    regions:\n      PIT: \""
                          << kPittsburghOsm.string() << "\"\n      MIA: \""
                          << WriteBrokenOsm().string()
                          << "\"\n    preload: " << (preload ? "true" : "false") << "\n";
    absl::StatusOr<std::unique_ptr<testing::ServerProcess>> server =
        testing::ServerProcess::Start({"--config", config.string()});
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = *std::move(server);
    channel_ = grpc::CreateChannel(server_->grpc_address(), grpc::InsecureChannelCredentials());
    maps_ = v1::MapService::NewStub(channel_);
  }

  grpc::Status LoadRegion(v1::City city, v1::Region* region) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    v1::LoadRegionRequest request;
    request.set_city(city);
    return maps_->LoadRegion(&context, request, region);
  }

  v1::ListRegionsResponse ListRegions() {
    grpc::ClientContext context;
    v1::ListRegionsResponse response;
    const grpc::Status status = maps_->ListRegions(&context, {}, &response);
    EXPECT_TRUE(status.ok()) << status.error_message();
    return response;
  }

  grpc::health::v1::HealthCheckResponse::ServingStatus Health(const std::string& service) {
    auto stub = grpc::health::v1::Health::NewStub(channel_);
    grpc::ClientContext context;
    grpc::health::v1::HealthCheckRequest request;
    request.set_service(service);
    grpc::health::v1::HealthCheckResponse response;
    const grpc::Status status = stub->Check(&context, request, &response);
    EXPECT_TRUE(status.ok()) << service << ": " << status.error_message();
    return response.status();
  }

  std::unique_ptr<testing::ServerProcess> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::MapService::Stub> maps_;
};

TEST_F(OsmServerTest, ListsConfiguredRegionsAsAbsentUntilLoaded) {
  StartWith(kConstantVelocity, /*preload=*/false);
  const v1::ListRegionsResponse listed = ListRegions();
  ASSERT_EQ(listed.regions_size(), 2);
  for (const v1::Region& region : listed.regions()) {
    EXPECT_EQ(region.state(), v1::REGION_STATE_ABSENT) << region.DebugString();
    EXPECT_EQ(region.source(), v1::MAP_SOURCE_OSM);
    EXPECT_EQ(region.version(), 0);
  }
  EXPECT_EQ(Health("hivt.v1.map/PIT"), grpc::health::v1::HealthCheckResponse::NOT_SERVING);
}

TEST_F(OsmServerTest, LoadRegionReportsReadyWithCountsAndChecksum) {
  StartWith(kConstantVelocity, /*preload=*/false);
  v1::Region region;
  const grpc::Status status = LoadRegion(v1::CITY_PITTSBURGH, &region);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(region.city(), v1::CITY_PITTSBURGH);
  EXPECT_EQ(region.state(), v1::REGION_STATE_READY) << region.reason();
  EXPECT_GT(region.lane_segments(), 100);
  EXPECT_GT(region.resident_bytes(), 0);
  EXPECT_EQ(region.source_sha256().size(), 64u);
  EXPECT_EQ(region.version(), 1);
  EXPECT_EQ(Health("hivt.v1.map/PIT"), grpc::health::v1::HealthCheckResponse::SERVING);
  absl::StatusOr<std::string> metrics = testing::HttpGet(server_->metrics_address(), "/metrics");
  ASSERT_TRUE(metrics.ok()) << metrics.status();
  EXPECT_NE(metrics->find(R"(hivt_osm_region_loads_total{city="PIT",result="ok"} 1)"),
            std::string::npos)
      << *metrics;
}

TEST_F(OsmServerTest, ABrokenFileFailsItsCityWithTheReasonAndNoOther) {
  StartWith(kConstantVelocity, /*preload=*/true);
  v1::Region miami;
  ASSERT_TRUE(LoadRegion(v1::CITY_MIAMI, &miami).ok());
  EXPECT_EQ(miami.state(), v1::REGION_STATE_FAILED);
  EXPECT_FALSE(miami.reason().empty());
  EXPECT_EQ(Health("hivt.v1.map/MIA"), grpc::health::v1::HealthCheckResponse::NOT_SERVING);
  v1::Region pittsburgh;
  ASSERT_TRUE(LoadRegion(v1::CITY_PITTSBURGH, &pittsburgh).ok());
  EXPECT_EQ(pittsburgh.state(), v1::REGION_STATE_READY) << pittsburgh.reason();
  EXPECT_EQ(Health(""), grpc::health::v1::HealthCheckResponse::SERVING) << "the server stays up";
}

TEST_F(OsmServerTest, LoadRegionNamesABadOrUnconfiguredCity) {
  StartWith(kConstantVelocity, /*preload=*/false);
  v1::Region region;
  const grpc::Status unspecified = LoadRegion(v1::CITY_UNSPECIFIED, &region);
  EXPECT_EQ(unspecified.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(unspecified.error_message().find("city"), std::string::npos);
  const grpc::Status unconfigured = LoadRegion(v1::CITY_DEARBORN, &region);
  EXPECT_EQ(unconfigured.error_code(), grpc::StatusCode::NOT_FOUND) << unconfigured.error_message();
}

// HiVT (official-format fixture weights, untrained) on a real Pittsburgh scene and the real
// OpenStreetMap extract around it. The model is described by the deprecated predictor keys
// (weights, name, map_radius_m, model.*), which must keep serving as they did.
TEST_F(OsmServerTest, PredictsWithTheOsmRegionOfTheScenesCity) {
  const fs::path weights = SharedPath("fixtures/hivt/c_hivt128_av2_single/weights.pt");
  if (!fs::exists(weights)) {
    GTEST_SKIP() << "HiVT fixture weights not found at " << weights << " (set HIVT_SHARED_DIR)";
  }
  StartWith("predictor:\n  kind: hivt\n  name: hivt-128-fixture\n  weights: \"" + weights.string() +
                "\"\n  map_radius_m: 125\n  model:\n    embed_dim: 128\n",
            /*preload=*/false);
  absl::StatusOr<scene::ScenarioFile> scenario =
      scene::ReadScenarioCsv(kPittsburghScene / "scenario.csv");
  ASSERT_TRUE(scenario.ok()) << scenario.status();
  client::SceneRequestOptions options;
  options.map_source = v1::MAP_SOURCE_OSM;
  absl::StatusOr<v1::Scene> scene = client::SceneFromScenario(*scenario, options);
  ASSERT_TRUE(scene.ok()) << scene.status();
  v1::PredictRequest request;
  *request.add_scenes() = *scene;
  auto stub = v1::PredictionService::NewStub(channel_);
  grpc::ClientContext context;
  // The first request for the city waits for its region to load (while_loading: wait).
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
  v1::PredictResponse response;
  const grpc::Status status = stub->Predict(&context, request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  const v1::SceneForecast& forecast = response.scenes(0);
  EXPECT_EQ(forecast.map_source_used(), v1::MAP_SOURCE_OSM) << forecast.fallback_reason();
  EXPECT_FALSE(forecast.fallback());
  EXPECT_EQ(forecast.map_version().rfind("osm:PIT@1 sha256:", 0), 0u) << forecast.map_version();
  ASSERT_GT(forecast.agents_size(), 0);
  testing::ExpectRankedFiniteForecasts(request.scenes(0), forecast, 6, 60, 50.0);
  absl::StatusOr<std::string> metrics = testing::HttpGet(server_->metrics_address(), "/metrics");
  ASSERT_TRUE(metrics.ok()) << metrics.status();
  EXPECT_NE(metrics->find(R"(hivt_scene_lane_segments_count{map_source="osm"} 1)"),
            std::string::npos)
      << *metrics;
}

// Liechtenstein, the bundled region outside the AV2 cities, end to end with the bundled HiVT OSM
// model: a synthetic Vaduz scene sent in WGS84 without a city or region is found in the region,
// served on its OSM lanes in its own frame, and answered in WGS84; converted back, the answer is
// the one the same scene gets in the region's frame, to well under a centimetre.
TEST(OsmRegionOutsideTheAv2CitiesTest, AVaduzSceneSentInWgs84IsFoundAndAnsweredInWgs84) {
  const fs::path config = fs::path(::testing::TempDir()) / "osm_server_liechtenstein.yaml";
  std::ofstream(config) << "maps:\n  osm:\n    regions:\n      liechtenstein:\n        file: \""
                        << (SourceDir() / "data/osm/liechtenstein-2024-03-04.osm.pbf").string()
                        << "\"\n        frame: {utm_zone: 32, origin_lat: 47.141, "
                           "origin_lon: 9.521}\n";
  absl::StatusOr<std::unique_ptr<testing::ServerProcess>> server =
      testing::ServerProcess::Start({"--config", config.string()});
  ASSERT_TRUE(server.ok()) << server.status();
  auto channel = grpc::CreateChannel((*server)->grpc_address(), grpc::InsecureChannelCredentials());
  auto maps = v1::MapService::NewStub(channel);
  v1::Region region;
  {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    v1::LoadRegionRequest request;
    request.set_name("liechtenstein");
    const grpc::Status status = maps->LoadRegion(&context, request, &region);
    ASSERT_TRUE(status.ok()) << status.error_message();
  }
  ASSERT_EQ(region.state(), v1::REGION_STATE_READY) << region.reason();
  EXPECT_EQ(region.city(), v1::CITY_UNSPECIFIED);
  EXPECT_EQ(region.frame().utm_zone(), 32);
  EXPECT_EQ(region.frame().origin().lat_deg(), 47.141);
  EXPECT_GT(region.lane_segments(), 100'000) << "the whole country's roads";
  EXPECT_EQ(region.polygon_size(), 4) << "the file's stated bounds";
  EXPECT_LT(region.bbox().min_lon_deg(), 9.521);
  EXPECT_GT(region.bbox().max_lat_deg(), 47.141);

  absl::StatusOr<scene::ScenarioFile> scenario = scene::ReadScenarioCsv(
      SourceDir() / "data/synthetic/liechtenstein/vaduz_000042/scenario.csv");
  ASSERT_TRUE(scenario.ok()) << scenario.status();
  ASSERT_FALSE(scenario->scene.city.has_value());
  ASSERT_EQ(scenario->scene.region, "liechtenstein");
  client::SceneRequestOptions options;
  options.map_source = v1::MAP_SOURCE_OSM;
  absl::StatusOr<v1::Scene> in_region = client::SceneFromScenario(*scenario, options);
  ASSERT_TRUE(in_region.ok()) << in_region.status();
  EXPECT_EQ(in_region->frame(), v1::COORDINATE_FRAME_REGION);
  v1::Scene in_wgs84 = *in_region;
  const geo::CityFrameParams frame = client::FrameOfRegion(region);
  ASSERT_TRUE(client::SceneToWgs84(frame, &in_wgs84).ok());

  auto predict = [&channel](const v1::Scene& scene, std::string* trailer) {
    auto stub = v1::PredictionService::NewStub(channel);
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    v1::PredictRequest request;
    *request.add_scenes() = scene;
    v1::PredictResponse response;
    const grpc::Status status = stub->Predict(&context, request, &response);
    EXPECT_TRUE(status.ok()) << status.error_message();
    const auto found = context.GetServerTrailingMetadata().find("x-hivt-region");
    if (found != context.GetServerTrailingMetadata().end()) {
      trailer->assign(found->second.data(), found->second.size());
    }
    return response;
  };
  std::string region_trailer;
  std::string wgs84_trailer;
  const v1::PredictResponse want = predict(*in_region, &region_trailer);
  v1::PredictResponse got = predict(in_wgs84, &wgs84_trailer);
  ASSERT_EQ(want.scenes_size(), 1);
  ASSERT_EQ(got.scenes_size(), 1);
  EXPECT_EQ(region_trailer, "liechtenstein");
  EXPECT_EQ(wgs84_trailer, "liechtenstein") << "found by the scene's position";
  for (const v1::SceneForecast* forecast : {&want.scenes(0), &got.scenes(0)}) {
    EXPECT_EQ(forecast->map_source_used(), v1::MAP_SOURCE_OSM) << forecast->fallback_reason();
    EXPECT_EQ(forecast->map_version().rfind("osm:liechtenstein@1 sha256:", 0), 0u)
        << forecast->map_version();
    EXPECT_EQ(forecast->map().region(), "liechtenstein");
  }
  // The WGS84 answer is in degrees around Vaduz.
  ASSERT_GT(got.scenes(0).agents_size(), 5);
  const v1::TrajectoryPoint& first = got.scenes(0).agents(0).trajectories(0).points(0);
  EXPECT_NEAR(first.x(), 9.52, 0.05);
  EXPECT_NEAR(first.y(), 47.14, 0.05);
  ASSERT_TRUE(client::ForecastFromWgs84(frame, got.mutable_scenes(0)).ok());
  ASSERT_EQ(got.scenes(0).agents_size(), want.scenes(0).agents_size());
  double max_error_m = 0.0;
  for (int a = 0; a < want.scenes(0).agents_size(); ++a) {
    const v1::AgentForecast& w = want.scenes(0).agents(a);
    const v1::AgentForecast& g = got.scenes(0).agents(a);
    ASSERT_EQ(g.track_id(), w.track_id());
    EXPECT_NEAR(std::remainder(g.heading_rad() - w.heading_rad(), 2 * M_PI), 0.0, 1e-5);
    ASSERT_EQ(g.trajectories_size(), w.trajectories_size());
    for (int k = 0; k < w.trajectories_size(); ++k) {
      ASSERT_EQ(g.trajectories(k).points_size(), w.trajectories(k).points_size());
      for (int p = 0; p < w.trajectories(k).points_size(); ++p) {
        max_error_m =
            std::max(max_error_m,
                     std::hypot(g.trajectories(k).points(p).x() - w.trajectories(k).points(p).x(),
                                g.trajectories(k).points(p).y() - w.trajectories(k).points(p).y()));
      }
    }
  }
  EXPECT_LT(max_error_m, 0.01);

  auto health = grpc::health::v1::Health::NewStub(channel);
  grpc::ClientContext context;
  grpc::health::v1::HealthCheckRequest request;
  request.set_service("hivt.v1.map/osm/liechtenstein");
  grpc::health::v1::HealthCheckResponse response;
  ASSERT_TRUE(health->Check(&context, request, &response).ok());
  EXPECT_EQ(response.status(), grpc::health::v1::HealthCheckResponse::SERVING);
}

}  // namespace
}  // namespace hivt

// Lanelet2 maps in the real hivt-server with its bundled HiVT models: a bundled Pittsburgh scene
// served on its HD map, on that map converted to Lanelet2 and sent inline, and on the same file
// preloaded by name gets the same lanes and the same forecasts; the preloaded map is listed,
// loaded and health-checked as a region of source LANELET2; a broken map is refused naming the
// element; and the Karlsruhe map, far from every configured region, serves a scene sent in WGS84.
#include <cmath>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <absl/strings/str_cat.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include "common/paths.h"
#include "common/status_macros.h"
#include "geo/city_frame.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "hivt/v1/prediction_service.grpc.pb.h"
#include "map/hd_map_loader.h"
#include "map/lanelet2_from_av2.h"
#include "map/lanelet2_map.h"
#include "scene/scenario_csv.h"
#include "scene/scene_dir.h"
#include "scene_request.h"
#include "support/forecast_checks.h"
#include "support/server_process.h"

namespace hivt {
namespace {

namespace fs = std::filesystem;

const fs::path kPittsburghScene =
    SourceDir() / "data/scenes/3bffdcff-c3a7-38b6-a0f2-64196d130958_s000";
const fs::path kKarlsruhe = SourceDir() / "data/lanelet2/karlsruhe_mapping_example.osm";
constexpr char kPreloadedName[] = "bloomfield-3bffdcff";

std::string ReadBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// One server for the suite's tests (ctest runs each test in a process of its own, side by side:
// each process writes its own files, so that no server sees its map change, and reload, under it).
struct SuiteServer {
  std::unique_ptr<testing::ServerProcess> server;
  std::string hd_json;       // the PIT scene's HD map
  std::string lanelet2_xml;  // the same map converted to Lanelet2, preloaded as kPreloadedName
  absl::Status status;       // why there is no server
};

absl::Status StartSuiteServer(SuiteServer& suite) {
  HIVT_ASSIGN_OR_RETURN(scene::SceneDir dir, scene::ReadSceneDir(kPittsburghScene));
  suite.hd_json = ReadBytes(*dir.hd_map_file);
  HIVT_ASSIGN_OR_RETURN(map::HdMap hd, map::LoadHdMapFile(*dir.hd_map_file));
  HIVT_ASSIGN_OR_RETURN(map_tool::Lanelet2Conversion converted,
                        map_tool::ConvertAv2ToLanelet2(hd, *geo::FindAv2CityFrame("PIT")));
  suite.lanelet2_xml = std::move(converted.osm_xml);
  const std::string own = absl::StrCat("lanelet2_server_", ::getpid());
  const fs::path file = fs::path(::testing::TempDir()) / (own + "_bloomfield.osm");
  std::ofstream(file, std::ios::binary) << suite.lanelet2_xml;
  const fs::path config = fs::path(::testing::TempDir()) / (own + ".yaml");
  std::ofstream(config) << "maps:\n  osm:\n    regions: {}\n  lanelet2:\n    maps:\n      "
                        << kPreloadedName << ": {file: \"" << file.string() << "\", region: PIT}\n";
  HIVT_ASSIGN_OR_RETURN(suite.server, testing::ServerProcess::Start({"--config", config.string()}));
  return absl::OkStatus();
}

// Started on first use; stopped (the server process with it) when the test process exits.
const SuiteServer& Suite() {
  static const SuiteServer suite = [] {
    SuiteServer started;
    started.status = StartSuiteServer(started);
    return started;
  }();
  return suite;
}

class Lanelet2ServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(Suite().status.ok()) << Suite().status;
    server_ = Suite().server.get();
    hd_json_ = &Suite().hd_json;
    lanelet2_xml_ = &Suite().lanelet2_xml;
    channel_ = grpc::CreateChannel(server_->grpc_address(), grpc::InsecureChannelCredentials());
  }

  static v1::Scene PittsburghScene() {
    absl::StatusOr<scene::ScenarioFile> scenario =
        scene::ReadScenarioCsv(kPittsburghScene / "scenario.csv");
    EXPECT_TRUE(scenario.ok()) << scenario.status();
    client::SceneRequestOptions options;
    options.map_source = v1::MAP_SOURCE_NONE;
    absl::StatusOr<v1::Scene> scene = client::SceneFromScenario(*scenario, options);
    EXPECT_TRUE(scene.ok()) << scene.status();
    return *scene;
  }

  grpc::Status Predict(const v1::Scene& scene, v1::PredictResponse* response) {
    auto stub = v1::PredictionService::NewStub(channel_);
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
    v1::PredictRequest request;
    *request.add_scenes() = scene;
    return stub->Predict(&context, request, response);
  }

  const testing::ServerProcess* server_ = nullptr;
  const std::string* hd_json_ = nullptr;
  const std::string* lanelet2_xml_ = nullptr;
  std::shared_ptr<grpc::Channel> channel_;
};

// Every point of `got` equals `want`'s, agent for agent and mode for mode.
void ExpectSameForecasts(const v1::SceneForecast& want, const v1::SceneForecast& got) {
  ASSERT_EQ(got.agents_size(), want.agents_size());
  double worst_m = 0.0;
  for (int a = 0; a < want.agents_size(); ++a) {
    ASSERT_EQ(got.agents(a).track_id(), want.agents(a).track_id());
    ASSERT_EQ(got.agents(a).trajectories_size(), want.agents(a).trajectories_size());
    for (int m = 0; m < want.agents(a).trajectories_size(); ++m) {
      const v1::Trajectory& w = want.agents(a).trajectories(m);
      const v1::Trajectory& g = got.agents(a).trajectories(m);
      EXPECT_NEAR(g.probability(), w.probability(), 1e-9);
      ASSERT_EQ(g.points_size(), w.points_size());
      for (int p = 0; p < w.points_size(); ++p) {
        worst_m = std::max(worst_m, std::hypot(g.points(p).x() - w.points(p).x(),
                                               g.points(p).y() - w.points(p).y()));
      }
    }
  }
  EXPECT_LE(worst_m, 1e-6);
}

TEST_F(Lanelet2ServerTest, TheHdMapInlineAsLanelet2OrPreloadedGivesTheSameForecasts) {
  v1::Scene hd = PittsburghScene();
  hd.set_map_source(v1::MAP_SOURCE_HD);
  hd.mutable_hd_map()->set_av2_map_json(*hd_json_);
  v1::Scene inline_lanelet2 = PittsburghScene();
  inline_lanelet2.set_map_source(v1::MAP_SOURCE_LANELET2);
  inline_lanelet2.mutable_lanelet2_map()->set_osm_xml(*lanelet2_xml_);
  v1::Scene preloaded = PittsburghScene();
  preloaded.set_map_source(v1::MAP_SOURCE_LANELET2);
  preloaded.mutable_lanelet2_map()->set_name(kPreloadedName);

  v1::PredictResponse want;
  grpc::Status status = Predict(hd, &want);
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_EQ(want.scenes(0).map_source_used(), v1::MAP_SOURCE_HD);
  testing::ExpectRankedFiniteForecasts(hd, want.scenes(0), 6, 60, 50.0);

  v1::PredictResponse by_bytes;
  status = Predict(inline_lanelet2, &by_bytes);
  ASSERT_TRUE(status.ok()) << status.error_message();
  const v1::SceneForecast& inline_forecast = by_bytes.scenes(0);
  EXPECT_EQ(inline_forecast.map_source_used(), v1::MAP_SOURCE_LANELET2)
      << inline_forecast.fallback_reason();
  EXPECT_FALSE(inline_forecast.fallback());
  EXPECT_EQ(inline_forecast.map_version().rfind("lanelet2:sha256:", 0), 0u)
      << inline_forecast.map_version();
  EXPECT_EQ(inline_forecast.map().content_id().size(), 7u + 64u);
  ExpectSameForecasts(want.scenes(0), inline_forecast);

  // The content id answers in place of the bytes.
  v1::Scene by_content = inline_lanelet2;
  by_content.mutable_lanelet2_map()->set_content_id(inline_forecast.map().content_id());
  v1::PredictResponse by_id;
  status = Predict(by_content, &by_id);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(by_id.scenes(0).map_version(), inline_forecast.map_version());

  v1::PredictResponse by_name;
  status = Predict(preloaded, &by_name);
  ASSERT_TRUE(status.ok()) << status.error_message();
  const v1::SceneForecast& named = by_name.scenes(0);
  EXPECT_EQ(named.map_source_used(), v1::MAP_SOURCE_LANELET2) << named.fallback_reason();
  EXPECT_EQ(named.map_version().rfind(absl::StrCat("lanelet2:", kPreloadedName, "@1 sha256:"), 0),
            0u)
      << named.map_version();
  EXPECT_EQ(named.map().name(), kPreloadedName);
  EXPECT_EQ(named.map().version(), 1);
  ExpectSameForecasts(want.scenes(0), named);

  absl::StatusOr<std::string> metrics = testing::HttpGet(server_->metrics_address(), "/metrics");
  ASSERT_TRUE(metrics.ok()) << metrics.status();
  for (const std::string& line : std::vector<std::string>{
           R"(hivt_inline_map_checks_total{map_source="lanelet2",result="parsed"} 1)",
           R"(hivt_inline_map_checks_total{map_source="lanelet2",result="same"} 1)",
           absl::StrCat(R"(hivt_map_region_loads_total{region=")", kPreloadedName,
                        R"(",result="ok",source="lanelet2"} 1)"),
       }) {
    EXPECT_NE(metrics->find(line), std::string::npos) << line;
  }
  EXPECT_NE(metrics->find(R"(hivt_predict_duration_seconds_count{map_source="lanelet2"})"),
            std::string::npos);
}

TEST_F(Lanelet2ServerTest, APreloadedMapIsARegionOfSourceLanelet2) {
  auto maps = v1::MapService::NewStub(channel_);
  v1::Region region;
  {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    v1::LoadRegionRequest request;
    request.set_name(kPreloadedName);
    request.set_source(v1::MAP_SOURCE_LANELET2);
    const grpc::Status status = maps->LoadRegion(&context, request, &region);
    ASSERT_TRUE(status.ok()) << status.error_message();
  }
  EXPECT_EQ(region.state(), v1::REGION_STATE_READY) << region.reason();
  EXPECT_EQ(region.source(), v1::MAP_SOURCE_LANELET2);
  EXPECT_EQ(region.city(), v1::CITY_UNSPECIFIED);
  EXPECT_GT(region.lane_segments(), 100);
  EXPECT_EQ(region.source_sha256().size(), 64u);
  EXPECT_GE(region.version(), 1);
  EXPECT_EQ(region.frame().origin_easting_m(), geo::FindAv2CityFrame("PIT")->origin_easting_m);
  EXPECT_GT(region.polygon_size(), 2);
  {
    grpc::ClientContext context;
    v1::ListRegionsResponse listed;
    ASSERT_TRUE(maps->ListRegions(&context, {}, &listed).ok());
    ASSERT_EQ(listed.regions_size(), 1);
    EXPECT_EQ(listed.regions(0).name(), kPreloadedName);
    EXPECT_EQ(listed.regions(0).source(), v1::MAP_SOURCE_LANELET2);
  }
  {
    // As an OSM region the name is unknown.
    grpc::ClientContext context;
    v1::LoadRegionRequest request;
    request.set_name(kPreloadedName);
    v1::Region unused;
    EXPECT_EQ(maps->LoadRegion(&context, request, &unused).error_code(), grpc::NOT_FOUND);
  }
  auto health = grpc::health::v1::Health::NewStub(channel_);
  grpc::ClientContext context;
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(absl::StrCat("hivt.v1.map/lanelet2/", kPreloadedName));
  grpc::health::v1::HealthCheckResponse response;
  ASSERT_TRUE(health->Check(&context, request, &response).ok());
  EXPECT_EQ(response.status(), grpc::health::v1::HealthCheckResponse::SERVING);
}

TEST_F(Lanelet2ServerTest, ABrokenInlineMapIsRefusedNamingTheSceneFieldAndTheElement) {
  v1::Scene scene = PittsburghScene();
  scene.set_map_source(v1::MAP_SOURCE_LANELET2);
  std::string broken = *lanelet2_xml_;
  const size_t member = broken.find("role=\"right\"");
  ASSERT_NE(member, std::string::npos);
  broken.replace(broken.rfind("<member", member), 0,
                 "<member type=\"way\" ref=\"1\" role=\"right\"/>");
  scene.mutable_lanelet2_map()->set_osm_xml(broken);
  v1::PredictResponse response;
  const grpc::Status status = Predict(scene, &response);
  EXPECT_EQ(status.error_code(), grpc::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("scenes[0].lanelet2_map.osm_xml: relation "),
            std::string::npos)
      << status.error_message();
  EXPECT_NE(status.error_message().find("has 2 right way members"), std::string::npos)
      << status.error_message();

  v1::Scene missing = PittsburghScene();
  missing.set_map_source(v1::MAP_SOURCE_LANELET2);
  const grpc::Status without = Predict(missing, &response);
  EXPECT_EQ(without.error_code(), grpc::INVALID_ARGUMENT);
  EXPECT_NE(without.error_message().find("scenes[0].lanelet2_map: required"), std::string::npos)
      << without.error_message();
}

// A vehicle driving along a Karlsruhe lanelet, sent in WGS84 with the map inline: no region holds
// it, so it is served in a frame made around it, on the map's lanes built in that frame.
TEST_F(Lanelet2ServerTest, TheKarlsruheMapServesASceneSentInWgs84) {
  const std::string xml = ReadBytes(kKarlsruhe);
  absl::StatusOr<geo::CityFrameParams> own = map::Lanelet2OwnFrame(xml);
  ASSERT_TRUE(own.ok()) << own.status();
  absl::StatusOr<map::Lanelet2Map> parsed = map::ParseLanelet2Map(xml, *own);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  // The longest one-way road lane, driven at about 8 m/s.
  const map::LanePolyline* road = nullptr;
  double longest_m = 0.0;
  for (const map::LaneletInfo& info : parsed->lanelets) {
    if (info.kept && info.one_way && info.subtype == "road" && info.length_m > longest_m) {
      for (const map::LanePolyline& piece : parsed->lanes.centerlines) {
        if (piece.id == info.id && piece.first_segment_index == 0) road = &piece;
      }
      longest_m = info.length_m;
    }
  }
  ASSERT_NE(road, nullptr);
  ASSERT_GT(longest_m, 40.0);
  const map::Point2 from = road->points_city_m.front();
  const map::Point2 to = road->points_city_m.back();
  const double length = std::hypot(to.x_m - from.x_m, to.y_m - from.y_m);
  absl::StatusOr<std::unique_ptr<geo::CityFrame>> frame = geo::CityFrame::Create(*own);
  ASSERT_TRUE(frame.ok()) << frame.status();
  v1::Scene scene;
  scene.set_scene_id("karlsruhe");
  scene.set_frame(v1::COORDINATE_FRAME_WGS84);
  scene.set_map_source(v1::MAP_SOURCE_LANELET2);
  scene.mutable_lanelet2_map()->set_osm_xml(xml);
  v1::Agent* agent = scene.add_agents();
  agent->set_track_id("car");
  agent->set_object_type(v1::OBJECT_TYPE_VEHICLE);
  agent->set_role(v1::AGENT_ROLE_FOCAL);
  for (int t = 0; t < 50; ++t) {
    const double s = std::min(1.0, 0.8 * t / length);
    absl::StatusOr<geo::LonLat> at = (*frame)->ToWgs84(
        geo::CityPoint{from.x_m + s * (to.x_m - from.x_m), from.y_m + s * (to.y_m - from.y_m)});
    ASSERT_TRUE(at.ok()) << at.status();
    v1::AgentState* state = agent->add_states();
    state->set_valid(true);
    state->set_x(at->lon_deg);
    state->set_y(at->lat_deg);
  }
  v1::PredictResponse response;
  const grpc::Status status = Predict(scene, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  const v1::SceneForecast& forecast = response.scenes(0);
  EXPECT_EQ(forecast.map_source_used(), v1::MAP_SOURCE_LANELET2) << forecast.fallback_reason();
  EXPECT_FALSE(forecast.fallback()) << forecast.fallback_reason();
  EXPECT_EQ(forecast.map().region(), "");
  ASSERT_EQ(forecast.agents_size(), 1);
  // Answered in WGS84: degrees around Karlsruhe.
  const v1::TrajectoryPoint& end = forecast.agents(0).trajectories(0).points(59);
  EXPECT_NEAR(end.x(), 8.42, 0.05);
  EXPECT_NEAR(end.y(), 49.0, 0.05);
}

}  // namespace
}  // namespace hivt

// WGS84 scenes at the edge: real scenes sent in WGS84 reach the core in their city frame, and
// their forecasts come back in WGS84.
#include "service/frames.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include <absl/strings/str_cat.h>
#include <gtest/gtest.h>

#include "common/error_reason.h"
#include "common/paths.h"
#include "common/status_macros.h"
#include "geo/enu_frame.h"
#include "geo/mgrs.h"
#include "geo/utm_frame.h"
#include "map/region_area.h"
#include "scene/rules.h"
#include "scene/scenario_csv.h"
#include "scene_request.h"
#include "service/proto_convert.h"
#include "service/request_builders.h"
#include "serving/constant_velocity_predictor.h"

namespace hivt::service {
namespace {

// The WGS84 ellipsoid's radii of curvature: metres per radian of latitude (meridional) and, times
// cos(latitude), of longitude (prime vertical).
struct Radii {
  double meridional_m;
  double prime_vertical_m;
};

Radii RadiiAt(double lat_deg) {
  constexpr double kA = 6'378'137.0;
  constexpr double kE2 = 0.0066943799901413165;
  const double s = std::sin(lat_deg * M_PI / 180.0);
  const double w = 1.0 - kE2 * s * s;
  return Radii{kA * (1.0 - kE2) / std::pow(w, 1.5), kA / std::sqrt(w)};
}

// Ground metres east and north from `from` to `to`, a few metres apart (ENU, first order).
std::array<double, 2> EnuM(geo::LonLat from, geo::LonLat to) {
  const double mid_lat_deg = (from.lat_deg + to.lat_deg) / 2.0;
  const Radii radii = RadiiAt(mid_lat_deg);
  return {(to.lon_deg - from.lon_deg) * M_PI / 180.0 * radii.prime_vertical_m *
              std::cos(mid_lat_deg * M_PI / 180.0),
          (to.lat_deg - from.lat_deg) * M_PI / 180.0 * radii.meridional_m};
}

geo::LonLat ToWgs84(geo::CityFrame& frame, double x_m, double y_m) {
  absl::StatusOr<geo::LonLat> wgs84 = frame.ToWgs84(geo::CityPoint{x_m, y_m});
  EXPECT_TRUE(wgs84.ok()) << wgs84.status();
  return wgs84.ok() ? *wgs84 : geo::LonLat{};
}

// A bundled AV2 scene as the client sends it, in its city frame.
v1::PredictRequest CitySceneRequest(const std::string& scene_dir) {
  absl::StatusOr<scene::ScenarioFile> scenario =
      scene::ReadScenarioCsv(SourceDir() / "data/scenes" / scene_dir / "scenario.csv");
  EXPECT_TRUE(scenario.ok()) << scenario.status();
  absl::StatusOr<v1::Scene> scene = client::SceneFromScenario(*scenario, {});
  EXPECT_TRUE(scene.ok()) << scene.status();
  v1::PredictRequest request;
  *request.add_scenes() = *scene;
  return request;
}

// How a caller holds a scene of an AV2 city: its map from the city frame into its own frame, and
// whether that frame's x and y are degrees (WGS84: directions are measured on the ground, in the
// local east-north frame) or metres along its own axes.
struct CallerView {
  std::string name;
  std::function<void(v1::Scene*)> set_frame;                // frame, local frame, city, region
  std::function<geo::CityPoint(geo::CityPoint)> from_city;  // city frame -> the caller's x, y
  bool lonlat = false;
  bool translation = false;  // from_city only shifts: directions are the city frame's as they are
};

// A direction at `at` (city frame, `angle_rad` from grid east) as the caller sees it: the image
// of a 1 m step centred on `at`, its angle and its length in the caller's metres (ground metres
// for WGS84). Independent of the grid factors and plane axes under test.
struct CallerDirection {
  double angle_rad = 0.0;
  double length = 0.0;
};
CallerDirection DirectionInView(const CallerView& view, geo::CityPoint at, double angle_rad) {
  if (view.translation) return {angle_rad, 1.0};
  const double half_x = 0.5 * std::cos(angle_rad);
  const double half_y = 0.5 * std::sin(angle_rad);
  const geo::CityPoint from = view.from_city({at.x_m - half_x, at.y_m - half_y});
  const geo::CityPoint to = view.from_city({at.x_m + half_x, at.y_m + half_y});
  const std::array<double, 2> step =
      view.lonlat ? EnuM({from.x_m, from.y_m}, {to.x_m, to.y_m})
                  : std::array<double, 2>{to.x_m - from.x_m, to.y_m - from.y_m};
  return {std::atan2(step[1], step[0]), std::hypot(step[0], step[1])};
}

// The request as the caller of `view` sends it: positions, headings and velocities mapped by the
// caller's own means.
v1::PredictRequest ToCallerRequest(v1::PredictRequest request, const CallerView& view) {
  for (v1::Scene& scene : *request.mutable_scenes()) {
    for (v1::Agent& agent : *scene.mutable_agents()) {
      for (v1::AgentState& state : *agent.mutable_states()) {
        if (!state.valid()) continue;
        const geo::CityPoint at{state.x(), state.y()};
        if (view.translation) {
          state.set_x(view.from_city(at).x_m);
          state.set_y(view.from_city(at).y_m);
          continue;
        }
        if (state.has_heading_rad()) {
          state.set_heading_rad(DirectionInView(view, at, state.heading_rad()).angle_rad);
        }
        const double speed_mps = std::hypot(state.velocity_x_mps(), state.velocity_y_mps());
        if (state.has_velocity_x_mps() && state.has_velocity_y_mps() && speed_mps > 0.0) {
          const CallerDirection velocity =
              DirectionInView(view, at, std::atan2(state.velocity_y_mps(), state.velocity_x_mps()));
          state.set_velocity_x_mps(speed_mps * velocity.length * std::cos(velocity.angle_rad));
          state.set_velocity_y_mps(speed_mps * velocity.length * std::sin(velocity.angle_rad));
        }
        const geo::CityPoint here = view.from_city(at);
        state.set_x(here.x_m);
        state.set_y(here.y_m);
      }
    }
    view.set_frame(&scene);
  }
  return request;
}

// WGS84, keeping the city.
CallerView Wgs84View(const std::string& city_code) {
  std::shared_ptr<geo::CityFrame> city = *geo::CityFrame::Create(city_code);
  return CallerView{"WGS84", [](v1::Scene* scene) { scene->set_frame(v1::COORDINATE_FRAME_WGS84); },
                    [city](geo::CityPoint at) {
                      const geo::LonLat wgs84 = ToWgs84(*city, at.x_m, at.y_m);
                      return geo::CityPoint{wgs84.lon_deg, wgs84.lat_deg};
                    },
                    true};
}

// The same request in WGS84, converted by the caller's own means: positions through CityFrame,
// headings and velocities by mapping a short step of the city-frame motion to lon/lat and
// measuring it on the ellipsoid (independent of the grid factors under test).
v1::PredictRequest ToWgs84Request(const v1::PredictRequest& request) {
  absl::StatusOr<scene::City> city = CityFromProto(request.scenes(0).city(), "city");
  EXPECT_TRUE(city.ok());
  return ToCallerRequest(request, Wgs84View(std::string(scene::CityCode(*city))));
}

constexpr char kMiamiScene[] = "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s000";
constexpr char kAustinScene[] = "0a1e6f0a-1817-4a98-b02e-db8c9327d151";

TEST(Wgs84FrameTest, RealScenesSentInWgs84ReachTheCoreInTheirCityFrameWithinOneCentimetre) {
  for (const char* scene_dir : {kMiamiScene, kAustinScene}) {
    const v1::PredictRequest city_request = CitySceneRequest(scene_dir);
    absl::StatusOr<std::vector<scene::SceneInput>> expected = FromProto(city_request, nullptr);
    ASSERT_TRUE(expected.ok()) << expected.status();
    std::vector<ResponseFrame> frames;
    absl::StatusOr<std::vector<scene::SceneInput>> converted =
        FromProto(ToWgs84Request(city_request), nullptr, &frames);
    ASSERT_TRUE(converted.ok()) << converted.status();
    ASSERT_EQ(frames.size(), 1u);
    EXPECT_TRUE(frames[0].caller.converts());
    const scene::SceneInput& want = (*expected)[0];
    const scene::SceneInput& got = (*converted)[0];
    ASSERT_EQ(got.agents.size(), want.agents.size());
    int checked = 0;
    double max_heading_turn_rad = 0.0;
    for (size_t a = 0; a < want.agents.size(); ++a) {
      ASSERT_EQ(got.agents[a].history.size(), want.agents[a].history.size());
      for (size_t t = 0; t < want.agents[a].history.size(); ++t) {
        const scene::AgentState& w = want.agents[a].history[t];
        const scene::AgentState& g = got.agents[a].history[t];
        ASSERT_EQ(g.valid, w.valid);
        if (!w.valid) continue;
        ++checked;
        ASSERT_LT(std::hypot(g.x_m - w.x_m, g.y_m - w.y_m), 0.01) << scene_dir << " " << a << t;
        ASSERT_EQ(g.heading_rad.has_value(), w.heading_rad.has_value());
        if (w.heading_rad) {
          // 1e-6 rad: the test's own first-order ENU step; the convergence itself is ~1e-2.
          EXPECT_NEAR(std::remainder(*g.heading_rad - *w.heading_rad, 2 * M_PI), 0.0, 1e-6)
              << scene_dir << " agent " << a << " state " << t;
        }
        if (w.velocity_x_mps && w.velocity_y_mps) {
          const double speed = std::hypot(*w.velocity_x_mps, *w.velocity_y_mps);
          // The scale factor matters here: grid and ground metres differ by up to 4e-4.
          EXPECT_NEAR(*g.velocity_x_mps, *w.velocity_x_mps, 1e-6 * speed + 1e-12);
          EXPECT_NEAR(*g.velocity_y_mps, *w.velocity_y_mps, 1e-6 * speed + 1e-12);
        }
      }
      const scene::AgentState& now = want.agents[a].history.back();
      if (now.valid) {
        ASSERT_EQ(frames[0].turn_now.count(want.agents[a].track_id), 1u);
        max_heading_turn_rad =
            std::max(max_heading_turn_rad,
                     std::abs(frames[0].turn_now.at(want.agents[a].track_id).angle_rad));
      }
    }
    EXPECT_GT(checked, 1000) << scene_dir;
    // Not a no-op: without the convergence the headings above would be off by this much.
    EXPECT_GT(max_heading_turn_rad, 1e-3) << scene_dir;
  }
}

TEST(Wgs84FrameTest, ForecastsOfWgs84ScenesAreTheCityFrameForecastsInWgs84) {
  const v1::PredictRequest city_request = CitySceneRequest(kMiamiScene);
  serving::ConstantVelocityPredictor predictor;
  std::vector<ResponseFrame> city_frames;
  absl::StatusOr<std::vector<scene::SceneInput>> city_scenes =
      FromProto(city_request, nullptr, &city_frames);
  ASSERT_TRUE(city_scenes.ok()) << city_scenes.status();
  absl::StatusOr<std::vector<scene::SceneForecast>> city_forecasts =
      predictor.Predict(*city_scenes);
  ASSERT_TRUE(city_forecasts.ok()) << city_forecasts.status();
  v1::SceneForecast city_out;
  ASSERT_TRUE(ToProto((*city_forecasts)[0], city_frames[0], &city_out).ok());

  std::vector<ResponseFrame> frames;
  absl::StatusOr<std::vector<scene::SceneInput>> scenes =
      FromProto(ToWgs84Request(city_request), nullptr, &frames);
  ASSERT_TRUE(scenes.ok()) << scenes.status();
  absl::StatusOr<std::vector<scene::SceneForecast>> forecasts = predictor.Predict(*scenes);
  ASSERT_TRUE(forecasts.ok()) << forecasts.status();
  v1::SceneForecast out;
  ASSERT_TRUE(ToProto((*forecasts)[0], frames[0], &out).ok());

  absl::StatusOr<std::unique_ptr<geo::CityFrame>> frame = geo::CityFrame::Create("MIA");
  ASSERT_TRUE(frame.ok()) << frame.status();
  ASSERT_GT(out.agents_size(), 10);
  ASSERT_EQ(out.agents_size(), city_out.agents_size());
  for (int a = 0; a < out.agents_size(); ++a) {
    const v1::AgentForecast& got = out.agents(a);
    const v1::AgentForecast& want = city_out.agents(a);
    ASSERT_EQ(got.track_id(), want.track_id());
    const FrameTurn& factors = frames[0].turn_now.at(got.track_id());
    // The forecast's heading comes from positions that went through PROJ and back (~1e-9 m).
    EXPECT_NEAR(
        std::remainder(got.heading_rad() - (want.heading_rad() - factors.angle_rad), 2 * M_PI), 0.0,
        1e-6)
        << got.track_id();
    EXPECT_LE(std::abs(got.heading_rad()), M_PI);
    ASSERT_EQ(got.trajectories_size(), want.trajectories_size());
    for (int k = 0; k < got.trajectories_size(); ++k) {
      EXPECT_EQ(got.trajectories(k).probability(), want.trajectories(k).probability());
      ASSERT_EQ(got.trajectories(k).points_size(), want.trajectories(k).points_size());
      for (int p = 0; p < got.trajectories(k).points_size(); ++p) {
        const v1::TrajectoryPoint& g = got.trajectories(k).points(p);
        const v1::TrajectoryPoint& w = want.trajectories(k).points(p);
        const geo::LonLat expected = ToWgs84(**frame, w.x(), w.y());
        ASSERT_NEAR(g.x(), expected.lon_deg, 1e-7) << got.track_id() << " mode " << k << " " << p;
        ASSERT_NEAR(g.y(), expected.lat_deg, 1e-7) << got.track_id() << " mode " << k << " " << p;
        EXPECT_NEAR(g.scale_longitudinal_m(), w.scale_longitudinal_m() / factors.scale, 1e-9);
        EXPECT_NEAR(g.scale_lateral_m(), w.scale_lateral_m() / factors.scale, 1e-9);
      }
    }
  }
}

// A scene of four pedestrians walking slowly east from `start` (the Pittsburgh origin by
// default), 50 steps, in WGS84.
v1::PredictRequest PittsburghWgs84Request(geo::LonLat start = {-80.0129, 40.4417}) {
  v1::PredictRequest request;
  v1::Scene* scene = request.add_scenes();
  scene->set_scene_id("s");
  scene->set_city(v1::CITY_PITTSBURGH);
  scene->set_frame(v1::COORDINATE_FRAME_WGS84);
  for (int i = 0; i < 4; ++i) {
    v1::Agent* agent = scene->add_agents();
    agent->set_track_id("a" + std::to_string(i));
    agent->set_object_type(v1::OBJECT_TYPE_PEDESTRIAN);
    for (int t = 0; t < 50; ++t) {
      v1::AgentState* state = agent->add_states();
      state->set_valid(true);
      state->set_x(start.lon_deg + 1e-6 * t);
      state->set_y(start.lat_deg + 1e-5 * i);
    }
  }
  return request;
}

void ExpectInvalid(const v1::PredictRequest& request, const std::string& field,
                   const std::string& what, map::RegionDirectory* regions = nullptr) {
  const absl::Status status = FromProto(request, regions).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
  EXPECT_NE(status.message().find(field + ": " + what), std::string::npos) << status;
}

TEST(Wgs84FrameTest, BadLatitudeOrLongitudeIsInvalidArgumentNamingTheField) {
  const std::string state = "scenes[0].agents[3].states[49]";
  v1::PredictRequest request = PittsburghWgs84Request();
  ASSERT_TRUE(FromProto(request, nullptr).ok());
  v1::AgentState* now = request.mutable_scenes(0)->mutable_agents(3)->mutable_states(49);
  now->set_y(95.0);
  ExpectInvalid(request, state + ".y", "latitude 95 outside [-90, 90]");
  now->set_y(40.4417);
  now->set_x(-200.0);
  ExpectInvalid(request, state + ".x", "longitude -200 outside [-180, 180]");
  now->set_x(std::nan(""));
  ExpectInvalid(request, state + ".x", "not finite");
  // Swapped: (40.44, -80.01) is a valid point in the Southern Ocean.
  now->set_x(40.4417);
  now->set_y(-80.0129);
  ExpectInvalid(request, state, "lon 40.4417, lat -80.0129 ");
  // In range and convertible, but in another city (Miami for a Pittsburgh scene).
  now->set_x(-80.1966);
  now->set_y(25.7745);
  ExpectInvalid(request, state, "lon -80.1966, lat 25.7745 lies ");
  const absl::Status status = FromProto(request, nullptr).status();
  EXPECT_NE(status.message().find("km from the origin of the PIT frame; a scene must lie within "
                                  "100 km of it"),
            std::string::npos)
      << status;
  EXPECT_EQ(ReasonOf(status), ErrorReason::kInvalidHistory);
  // An invalid state's coordinates are ignored, as in the city frame.
  now->set_valid(false);
  EXPECT_TRUE(FromProto(request, nullptr).ok());
}

TEST(Wgs84FrameTest, EachThreadKeepsOneCityFramePerFrame) {
  const geo::CityFrameParams miami = *geo::FindAv2CityFrame("MIA");
  absl::StatusOr<geo::CityFrame*> first = ThreadCityFrame(miami);
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_EQ(*ThreadCityFrame(miami), *first);
  EXPECT_EQ((*first)->Params().code, "MIA");
  EXPECT_NE(*ThreadCityFrame(*geo::FindAv2CityFrame("PIT")), *first);
  geo::CityFrame* other_thread = nullptr;
  std::thread([&other_thread, &miami] { other_thread = *ThreadCityFrame(miami); }).join();
  EXPECT_NE(other_thread, *first);
}

TEST(Wgs84FrameTest, PrintsTheCostOfConvertingARealScene) {
  // Prints, never asserts (sanitizer builds are slow): FromProto of the largest bundled scene in
  // both frames, and the WGS84 forecast's way back, after a warm-up that makes the CityFrame.
  const v1::PredictRequest city_request = CitySceneRequest(kMiamiScene);
  const v1::PredictRequest wgs84_request = ToWgs84Request(city_request);
  std::vector<ResponseFrame> frames;
  ASSERT_TRUE(FromProto(wgs84_request, nullptr, &frames).ok());
  int states = 0;
  for (const v1::Agent& agent : wgs84_request.scenes(0).agents()) {
    for (const v1::AgentState& state : agent.states()) states += state.valid() ? 1 : 0;
  }
  auto seconds_per_call = [](auto&& call) {
    constexpr int kRuns = 20;
    const auto start = std::chrono::steady_clock::now();
    for (int i = 0; i < kRuns; ++i) call();
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() / kRuns;
  };
  const double city_s = seconds_per_call([&] { (void)FromProto(city_request, nullptr); });
  const double wgs84_s =
      seconds_per_call([&] { (void)FromProto(wgs84_request, nullptr, &frames); });
  serving::ConstantVelocityPredictor predictor;
  const std::vector<scene::SceneForecast> forecasts =
      *predictor.Predict(*FromProto(city_request, nullptr));
  int points = 0;
  for (const scene::AgentForecast& agent : forecasts[0].agents) {
    for (const scene::ForecastMode& mode : agent.modes) {
      points += static_cast<int>(mode.points_m.size());
    }
  }
  const double out_city_s = seconds_per_call([&] {
    v1::SceneForecast out;
    ToProto(forecasts[0], &out);
  });
  const double out_wgs84_s = seconds_per_call([&] {
    v1::SceneForecast out;
    (void)ToProto(forecasts[0], frames[0], &out);
  });
  std::printf(
      "WGS84 scene in: %d valid states, FromProto %.3f ms (city frame %.3f ms): %.3f us per "
      "state\nWGS84 forecast out: %d points, ToProto %.3f ms (city frame %.3f ms): %.3f us per "
      "point\n",
      states, wgs84_s * 1e3, city_s * 1e3, (wgs84_s - city_s) / states * 1e6, points,
      out_wgs84_s * 1e3, out_city_s * 1e3, (out_wgs84_s - out_city_s) / points * 1e6);
}

// ---- Regions, local frames and the round trips of docs/api.md section 2 ----

constexpr char kPittsburghScene[] = "3bffdcff-c3a7-38b6-a0f2-64196d130958_s000";  // in Bloomfield
const map::LonLatBox kBloomfieldBox{-79.9590815, 40.4588319, -79.9452743, 40.4672439};

// The regions a test configures: fixed frames and areas, found by a RegionLocator as RegionCache
// finds them.
class FakeRegions final : public map::RegionDirectory {
 public:
  void Add(const geo::CityFrameParams& frame, const map::RegionArea& area) {
    regions_[frame.code] = {frame, area};
    std::vector<map::RegionLocator::Entry> entries;
    for (const auto& [name, region] : regions_) entries.push_back({name, region.second});
    locator_ = map::RegionLocator(std::move(entries));
  }
  std::optional<geo::CityFrameParams> Frame(const std::string& name) const override {
    auto it = regions_.find(name);
    if (it == regions_.end()) return std::nullopt;
    return it->second.first;
  }
  std::optional<map::RegionArea> Area(const std::string& name) override {
    auto it = regions_.find(name);
    if (it == regions_.end()) return std::nullopt;
    return it->second.second;
  }
  std::optional<std::string> Find(const geo::LonLat& point) override {
    return locator_.Find(point);
  }

 private:
  std::map<std::string, std::pair<geo::CityFrameParams, map::RegionArea>> regions_;
  map::RegionLocator locator_;
};

geo::CityFrameParams BloomfieldFrame() {
  return *geo::UtmFrameAt(geo::LonLat{-79.952, 40.463}, 0, "bloomfield");
}

// Bloomfield as a region of its own (with its pinned frame and the box of its extract).
FakeRegions BloomfieldRegions() {
  FakeRegions regions;
  regions.Add(BloomfieldFrame(), map::AreaOfBox(kBloomfieldBox));
  return regions;
}

const geo::CityFrameParams& Pittsburgh() {
  static const geo::CityFrameParams params = *geo::FindAv2CityFrame("PIT");
  return params;
}

// A point of the Pittsburgh frame in WGS84.
geo::LonLat PittsburghLonLat(double x_m, double y_m) {
  std::unique_ptr<geo::CityFrame> frame = *geo::CityFrame::Create("PIT");
  return ToWgs84(*frame, x_m, y_m);
}

// Near the middle of kPittsburghScene: the local frames' origins lie here.
constexpr double kNearSceneX = 5000.0;
constexpr double kNearSceneY = 2500.0;

CallerView Av2CityView() {
  return CallerView{"AV2_CITY",
                    [](v1::Scene* scene) { scene->set_frame(v1::COORDINATE_FRAME_AV2_CITY); },
                    [](geo::CityPoint at) { return at; }, false, true};
}

CallerView RegionPitView() {
  return CallerView{"REGION PIT",
                    [](v1::Scene* scene) {
                      scene->set_frame(v1::COORDINATE_FRAME_REGION);
                      scene->set_city(v1::CITY_UNSPECIFIED);
                      scene->set_region("PIT");
                    },
                    [](geo::CityPoint at) { return at; }, false, true};
}

// WGS84 without city or region: the server finds Bloomfield.
CallerView Wgs84FoundView() {
  CallerView view = Wgs84View("PIT");
  view.name = "WGS84, region found";
  view.set_frame = [](v1::Scene* scene) {
    scene->set_frame(v1::COORDINATE_FRAME_WGS84);
    scene->set_city(v1::CITY_UNSPECIFIED);
  };
  return view;
}

// The tangent plane at `origin`.
CallerView EnuView(geo::LonLat origin) {
  std::shared_ptr<geo::CityFrame> city = *geo::CityFrame::Create("PIT");
  std::shared_ptr<geo::EnuFrame> plane = *geo::EnuFrame::Create(origin);
  return CallerView{"LOCAL_ENU",
                    [origin](v1::Scene* scene) {
                      scene->set_frame(v1::COORDINATE_FRAME_LOCAL_ENU);
                      v1::LonLat* at = scene->mutable_local_frame()->mutable_origin_wgs84();
                      at->set_lon_deg(origin.lon_deg);
                      at->set_lat_deg(origin.lat_deg);
                    },
                    [city, plane](geo::CityPoint at) {
                      const geo::LonLat wgs84 = ToWgs84(*city, at.x_m, at.y_m);
                      geo::EnuPoint enu;
                      EXPECT_TRUE(plane->ToEnu({&wgs84, 1}, {&enu, 1}).ok());
                      return geo::CityPoint{enu.east_m, enu.north_m};
                    }};
}
CallerView EnuNearSceneView() {
  return EnuView(PittsburghLonLat(kNearSceneX + 300.0, kNearSceneY - 200.0));
}

// LOCAL_UTM with `grid` the caller's frame (a UTM zone minus an origin), sent as `set_origin`
// sets it; the map goes through WGS84 and PROJ unless the zone is Pittsburgh's.
CallerView UtmView(std::string name, const geo::CityFrameParams& grid,
                   const std::function<void(v1::LocalFrame*)>& set_origin) {
  std::function<geo::CityPoint(geo::CityPoint)> from_city;
  const bool same_zone = grid.utm_zone == Pittsburgh().utm_zone;
  if (same_zone) {
    const double dx = Pittsburgh().origin_easting_m - grid.origin_easting_m;
    const double dy = Pittsburgh().origin_northing_m - grid.origin_northing_m;
    from_city = [dx, dy](geo::CityPoint at) { return geo::CityPoint{at.x_m + dx, at.y_m + dy}; };
  } else {
    std::shared_ptr<geo::CityFrame> city = *geo::CityFrame::Create("PIT");
    std::shared_ptr<geo::CityFrame> caller = *geo::CityFrame::Create(grid);
    from_city = [city, caller](geo::CityPoint at) {
      absl::StatusOr<geo::CityPoint> mapped = caller->ToCity(ToWgs84(*city, at.x_m, at.y_m));
      EXPECT_TRUE(mapped.ok()) << mapped.status();
      return mapped.ok() ? *mapped : geo::CityPoint{};
    };
  }
  return CallerView{std::move(name),
                    [set_origin](v1::Scene* scene) {
                      scene->set_frame(v1::COORDINATE_FRAME_LOCAL_UTM);
                      set_origin(scene->mutable_local_frame());
                    },
                    from_city, false, same_zone};
}

// origin_wgs84 near the scene, in `zone` (0: the origin's, Pittsburgh's 17).
CallerView UtmNearSceneView(int zone) {
  const geo::LonLat origin = PittsburghLonLat(kNearSceneX - 700.0, kNearSceneY + 400.0);
  return UtmView(absl::StrCat("LOCAL_UTM zone ", zone), *geo::UtmFrameAt(origin, zone, "caller"),
                 [origin, zone](v1::LocalFrame* frame) {
                   frame->mutable_origin_wgs84()->set_lon_deg(origin.lon_deg);
                   frame->mutable_origin_wgs84()->set_lat_deg(origin.lat_deg);
                   frame->set_utm_zone(zone);
                 });
}

// Pittsburgh lies in the 100 km square 17TNE (zone 17, band T, column N, row E).
constexpr char kPittsburghSquare[] = "17TNE";

CallerView UtmMgrsView() {
  return UtmView("LOCAL_UTM 17TNE", *geo::MgrsFrame(kPittsburghSquare),
                 [](v1::LocalFrame* frame) { frame->set_origin_mgrs(kPittsburghSquare); });
}

std::vector<CallerView> EveryView() {
  return {Av2CityView(),      RegionPitView(),     Wgs84View("PIT"), Wgs84FoundView(),
          EnuNearSceneView(), UtmNearSceneView(0), UtmMgrsView(),    UtmNearSceneView(18)};
}

// Expects `got`'s valid states to be `want`'s shifted by `offset` (core frames of one zone),
// within `tolerance_m` and `tolerance_rad`; the number of states compared.
int ExpectSameStates(const scene::SceneInput& want, const scene::SceneInput& got,
                     const std::string& label, geo::CityPoint offset, double tolerance_m,
                     double tolerance_rad) {
  EXPECT_EQ(got.agents.size(), want.agents.size()) << label;
  int checked = 0;
  for (size_t a = 0; a < std::min(got.agents.size(), want.agents.size()); ++a) {
    const std::vector<scene::AgentState>& w_history = want.agents[a].history;
    const std::vector<scene::AgentState>& g_history = got.agents[a].history;
    EXPECT_EQ(g_history.size(), w_history.size()) << label;
    for (size_t t = 0; t < std::min(g_history.size(), w_history.size()); ++t) {
      const scene::AgentState& w = w_history[t];
      const scene::AgentState& g = g_history[t];
      EXPECT_EQ(g.valid, w.valid) << label;
      if (!w.valid) continue;
      ++checked;
      const std::string where = absl::StrCat(label, ": agent ", a, " state ", t);
      EXPECT_LE(std::hypot(g.x_m - (w.x_m + offset.x_m), g.y_m - (w.y_m + offset.y_m)), tolerance_m)
          << where;
      EXPECT_EQ(g.heading_rad.has_value(), w.heading_rad.has_value()) << where;
      if (w.heading_rad && g.heading_rad) {
        EXPECT_LE(std::abs(std::remainder(*g.heading_rad - *w.heading_rad, 2 * M_PI)),
                  tolerance_rad)
            << where;
      }
      if (w.velocity_x_mps && w.velocity_y_mps && g.velocity_x_mps && g.velocity_y_mps) {
        const double speed = std::hypot(*w.velocity_x_mps, *w.velocity_y_mps);
        EXPECT_LE(std::hypot(*g.velocity_x_mps - *w.velocity_x_mps,
                             *g.velocity_y_mps - *w.velocity_y_mps),
                  1e-6 * speed + 1e-12)
            << where;
      }
    }
  }
  return checked;
}

// The city-frame request of kPittsburghScene, its scenes and its forecast.
struct CityAnswer {
  v1::PredictRequest request;
  scene::SceneInput scene;
  v1::SceneForecast forecast;
};

absl::StatusOr<v1::SceneForecast> Answer(const v1::PredictRequest& request,
                                         map::RegionDirectory* regions,
                                         std::vector<scene::SceneInput>* scenes,
                                         ResponseFrame* frame) {
  std::vector<ResponseFrame> frames;
  HIVT_ASSIGN_OR_RETURN(*scenes, FromProto(request, regions, &frames));
  serving::ConstantVelocityPredictor predictor;
  HIVT_ASSIGN_OR_RETURN(std::vector<scene::SceneForecast> forecasts, predictor.Predict(*scenes));
  v1::SceneForecast out;
  HIVT_RETURN_IF_ERROR(ToProto(forecasts[0], frames[0], &out));
  *frame = frames[0];
  return out;
}

const CityAnswer& PittsburghCityAnswer() {
  static const CityAnswer* answer = [] {
    auto* city = new CityAnswer;
    city->request = CitySceneRequest(kPittsburghScene);
    std::vector<scene::SceneInput> scenes;
    ResponseFrame frame;
    absl::StatusOr<v1::SceneForecast> forecast = Answer(city->request, nullptr, &scenes, &frame);
    EXPECT_TRUE(forecast.ok()) << forecast.status();
    if (forecast.ok()) {
      city->scene = scenes[0];
      city->forecast = *forecast;
    }
    return city;
  }();
  return *answer;
}

// Expects `out`, answered in `view`'s frame, to be the city-frame answer as the caller sees it:
// points within 1 cm, each agent's heading within 1e-6 rad, probabilities equal.
void ExpectForecastInView(const CityAnswer& city, const v1::SceneForecast& out,
                          const CallerView& view) {
  ASSERT_GT(out.agents_size(), 5) << view.name;
  ASSERT_EQ(out.agents_size(), city.forecast.agents_size()) << view.name;
  std::map<std::string, geo::CityPoint> now;
  for (const scene::AgentInput& agent : city.scene.agents) {
    now[agent.track_id] = {agent.history.back().x_m, agent.history.back().y_m};
  }
  for (int a = 0; a < out.agents_size(); ++a) {
    const v1::AgentForecast& got = out.agents(a);
    const v1::AgentForecast& want = city.forecast.agents(a);
    ASSERT_EQ(got.track_id(), want.track_id()) << view.name;
    const std::string label = absl::StrCat(view.name, ": ", got.track_id());
    EXPECT_LE(std::abs(std::remainder(
                  got.heading_rad() -
                      DirectionInView(view, now.at(got.track_id()), want.heading_rad()).angle_rad,
                  2 * M_PI)),
              1e-6)
        << label;
    ASSERT_EQ(got.trajectories_size(), want.trajectories_size()) << label;
    for (int k = 0; k < got.trajectories_size(); ++k) {
      EXPECT_EQ(got.trajectories(k).probability(), want.trajectories(k).probability()) << label;
      ASSERT_EQ(got.trajectories(k).points_size(), want.trajectories(k).points_size()) << label;
      for (int p = 0; p < got.trajectories(k).points_size(); ++p) {
        const v1::TrajectoryPoint& g = got.trajectories(k).points(p);
        const v1::TrajectoryPoint& w = want.trajectories(k).points(p);
        const geo::CityPoint expected = view.from_city({w.x(), w.y()});
        const std::array<double, 2> miss =
            view.lonlat ? EnuM({expected.x_m, expected.y_m}, {g.x(), g.y()})
                        : std::array<double, 2>{g.x() - expected.x_m, g.y() - expected.y_m};
        ASSERT_LT(std::hypot(miss[0], miss[1]), 0.01) << label << " mode " << k << " point " << p;
      }
    }
  }
}

// Sends the Pittsburgh scene as the caller of `view` does: its states reach the core within
// 1 cm and 1e-6 rad, and its forecast comes back in the caller's frame. The frame it was served in.
ResponseFrame ExpectRoundTrip(const CallerView& view, map::RegionDirectory* regions) {
  const CityAnswer& city = PittsburghCityAnswer();
  std::vector<scene::SceneInput> scenes;
  ResponseFrame frame;
  absl::StatusOr<v1::SceneForecast> out =
      Answer(ToCallerRequest(city.request, view), regions, &scenes, &frame);
  EXPECT_TRUE(out.ok()) << view.name << ": " << out.status();
  if (!out.ok()) return frame;
  EXPECT_EQ(frame.core.utm_zone, Pittsburgh().utm_zone) << view.name;
  const geo::CityPoint offset{Pittsburgh().origin_easting_m - frame.core.origin_easting_m,
                              Pittsburgh().origin_northing_m - frame.core.origin_northing_m};
  EXPECT_GT(ExpectSameStates(city.scene, scenes[0], view.name, offset, 0.01, 1e-6), 1000)
      << view.name;
  ExpectForecastInView(city, *out, view);
  return frame;
}

TEST(RegionFrameTest, AnAv2CodeAsRegionEqualsTheAv2CityFrameBitForBit) {
  const CityAnswer& city = PittsburghCityAnswer();
  FakeRegions regions = BloomfieldRegions();
  for (map::RegionDirectory* directory : {static_cast<map::RegionDirectory*>(nullptr),
                                          static_cast<map::RegionDirectory*>(&regions)}) {
    std::vector<scene::SceneInput> scenes;
    ResponseFrame frame;
    absl::StatusOr<v1::SceneForecast> out =
        Answer(ToCallerRequest(city.request, RegionPitView()), directory, &scenes, &frame);
    ASSERT_TRUE(out.ok()) << out.status();
    EXPECT_EQ(scenes[0].city, scene::City::kPittsburgh);
    EXPECT_EQ(scenes[0].region, "PIT");
    EXPECT_EQ(frame.region, "PIT");
    EXPECT_FALSE(frame.caller.converts());
    EXPECT_EQ(ExpectSameStates(city.scene, scenes[0], "REGION PIT", {}, 0.0, 0.0),
              ExpectSameStates(city.scene, city.scene, "AV2_CITY", {}, 0.0, 0.0));
    for (size_t a = 0; a < scenes[0].agents.size(); ++a) {
      for (size_t t = 0; t < scenes[0].agents[a].history.size(); ++t) {
        const scene::AgentState& g = scenes[0].agents[a].history[t];
        const scene::AgentState& w = city.scene.agents[a].history[t];
        ASSERT_EQ(g.x_m, w.x_m);
        ASSERT_EQ(g.y_m, w.y_m);
        ASSERT_EQ(g.heading_rad, w.heading_rad);
        ASSERT_EQ(g.velocity_x_mps, w.velocity_x_mps);
        ASSERT_EQ(g.velocity_y_mps, w.velocity_y_mps);
      }
    }
    EXPECT_EQ(out->SerializeAsString(), city.forecast.SerializeAsString());
  }
}

TEST(RegionFrameTest, AWgs84SceneWithoutCityOrRegionIsServedInTheRegionThatHoldsIt) {
  FakeRegions regions = BloomfieldRegions();
  const ResponseFrame frame = ExpectRoundTrip(Wgs84FoundView(), &regions);
  EXPECT_EQ(frame.region, "bloomfield");
  EXPECT_EQ(frame.core.origin_easting_m, BloomfieldFrame().origin_easting_m);
  EXPECT_EQ(frame.core.origin_northing_m, BloomfieldFrame().origin_northing_m);
  std::vector<scene::SceneInput> scenes;
  ResponseFrame again;
  ASSERT_TRUE(Answer(ToCallerRequest(PittsburghCityAnswer().request, Wgs84FoundView()), &regions,
                     &scenes, &again)
                  .ok());
  EXPECT_EQ(scenes[0].region, "bloomfield");
  EXPECT_EQ(scenes[0].city, std::nullopt);
}

TEST(RegionFrameTest, AWgs84SceneOutsideEveryRegionGetsAFrameAroundItsReferenceAgent) {
  // Miami's scene, and Bloomfield the only region.
  FakeRegions regions = BloomfieldRegions();
  v1::PredictRequest request = ToWgs84Request(CitySceneRequest(kMiamiScene));
  request.mutable_scenes(0)->set_city(v1::CITY_UNSPECIFIED);
  std::vector<ResponseFrame> frames;
  absl::StatusOr<std::vector<scene::SceneInput>> scenes = FromProto(request, &regions, &frames);
  ASSERT_TRUE(scenes.ok()) << scenes.status();
  EXPECT_EQ(frames[0].region, "");
  EXPECT_EQ((*scenes)[0].region, "");
  EXPECT_EQ((*scenes)[0].city, std::nullopt);
  EXPECT_EQ(frames[0].core.utm_zone, 17);
  // The reference agent now lies within 708 m of the made frame's origin (a 1 km grid point).
  const int reference = scene::ReferenceAgentIndex((*scenes)[0]);
  ASSERT_GE(reference, 0);
  const scene::AgentState& now = (*scenes)[0].agents[reference].history.back();
  EXPECT_LT(std::hypot(now.x_m, now.y_m), 708.0);
  // And its forecast still comes back in WGS84 as the city frame's, within 1 cm.
  serving::ConstantVelocityPredictor predictor;
  absl::StatusOr<std::vector<scene::SceneForecast>> forecasts = predictor.Predict(*scenes);
  ASSERT_TRUE(forecasts.ok()) << forecasts.status();
  v1::SceneForecast out;
  ASSERT_TRUE(ToProto((*forecasts)[0], frames[0], &out).ok());
  std::vector<ResponseFrame> city_frames;
  absl::StatusOr<std::vector<scene::SceneInput>> city_scenes =
      FromProto(CitySceneRequest(kMiamiScene), nullptr, &city_frames);
  ASSERT_TRUE(city_scenes.ok());
  const std::vector<scene::SceneForecast> city_forecasts = *predictor.Predict(*city_scenes);
  std::unique_ptr<geo::CityFrame> miami = *geo::CityFrame::Create("MIA");
  ASSERT_EQ(out.agents_size(), static_cast<int>(city_forecasts[0].agents.size()));
  for (int a = 0; a < out.agents_size(); ++a) {
    const scene::ForecastMode& want = city_forecasts[0].agents[a].modes[0];
    const v1::Trajectory& got = out.agents(a).trajectories(0);
    ASSERT_EQ(got.points_size(), static_cast<int>(want.points_m.size()));
    for (int p = 0; p < got.points_size(); ++p) {
      const geo::LonLat expected = ToWgs84(*miami, want.points_m[p][0], want.points_m[p][1]);
      const std::array<double, 2> miss = EnuM(expected, {got.points(p).x(), got.points(p).y()});
      ASSERT_LT(std::hypot(miss[0], miss[1]), 0.01) << a << " " << p;
    }
  }
}

TEST(LocalFrameTest, LocalEnuScenesReachTheCityFrameAndTheirForecastsComeBackOnTheirPlane) {
  const ResponseFrame frame = ExpectRoundTrip(EnuNearSceneView(), nullptr);
  EXPECT_EQ(frame.caller.kind, CallerFrame::Kind::kLocalEnu);
  EXPECT_EQ(frame.region, "PIT");
}

// The plane's distortion grows as the square of the distance: 9 km out it reaches 1e-6.
TEST(LocalFrameTest, LocalEnuScenesNineKilometresFromThePlanesOriginStillRoundTrip) {
  ExpectRoundTrip(EnuView(PittsburghLonLat(kNearSceneX - 6'400.0, kNearSceneY - 6'400.0)), nullptr);
}

TEST(LocalFrameTest, AnEnuStateBeyondTenKilometresIsInvalidArgumentNamingTheState) {
  v1::PredictRequest request = ToCallerRequest(PittsburghCityAnswer().request, EnuNearSceneView());
  ASSERT_TRUE(FromProto(request, nullptr).ok());
  // The last agent's first valid state.
  v1::Agent* agent = request.mutable_scenes(0)->mutable_agents(request.scenes(0).agents_size() - 1);
  int t = 0;
  while (!agent->states(t).valid()) ++t;
  v1::AgentState* state = agent->mutable_states(t);
  state->set_x(8'000.0);
  state->set_y(6'001.0);  // 10.0006 km from the origin
  ExpectInvalid(
      request,
      absl::StrCat("scenes[0].agents[", request.scenes(0).agents_size() - 1, "].states[", t, "]"),
      "");
  const absl::Status status = FromProto(request, nullptr).status();
  EXPECT_NE(status.message().find("LOCAL_UTM"), std::string::npos) << status;
  state->set_y(5'999.0);  // 9.9995 km
  EXPECT_TRUE(FromProto(request, nullptr).ok());
}

TEST(LocalFrameTest, LocalUtmInTheCitysZoneIsAnExactTranslationWithHeadingsUnchanged) {
  const CallerView view = UtmNearSceneView(0);
  const ResponseFrame frame = ExpectRoundTrip(view, nullptr);
  ASSERT_TRUE(frame.caller.utm.has_value());
  EXPECT_EQ(frame.caller.utm->utm_zone, 17) << "zone 0: the origin's";
  const CityAnswer& city = PittsburghCityAnswer();
  absl::StatusOr<std::vector<scene::SceneInput>> scenes =
      FromProto(ToCallerRequest(city.request, view), nullptr);
  ASSERT_TRUE(scenes.ok()) << scenes.status();
  // Translated there and back: positions to rounding, headings and velocities bit for bit.
  EXPECT_GT(ExpectSameStates(city.scene, (*scenes)[0], view.name, {}, 1e-9, 0.0), 1000);
  for (size_t a = 0; a < city.scene.agents.size(); ++a) {
    for (size_t t = 0; t < city.scene.agents[a].history.size(); ++t) {
      const scene::AgentState& w = city.scene.agents[a].history[t];
      const scene::AgentState& g = (*scenes)[0].agents[a].history[t];
      if (!w.valid) continue;
      ASSERT_EQ(g.heading_rad, w.heading_rad) << a << " " << t;
      ASSERT_EQ(g.velocity_x_mps, w.velocity_x_mps) << a << " " << t;
      ASSERT_EQ(g.velocity_y_mps, w.velocity_y_mps) << a << " " << t;
    }
  }
}

TEST(LocalFrameTest, LocalUtmFromAnMgrsSquareIsTheGridMinusTheSquaresCorner) {
  // The scene lies in the square, so its grid coordinates are its UTM ones less the corner's.
  absl::StatusOr<geo::MgrsCell> square = geo::MgrsToUtm(kPittsburghSquare);
  ASSERT_TRUE(square.ok()) << square.status();
  const double easting_m = Pittsburgh().origin_easting_m + kNearSceneX;
  const double northing_m = Pittsburgh().origin_northing_m + kNearSceneY;
  EXPECT_EQ(square->utm_zone, 17);
  EXPECT_GE(easting_m, square->easting_m);
  EXPECT_LT(easting_m, square->easting_m + square->cell_size_m);
  EXPECT_GE(northing_m, square->northing_m);
  EXPECT_LT(northing_m, square->northing_m + square->cell_size_m);
  const ResponseFrame frame = ExpectRoundTrip(UtmMgrsView(), nullptr);
  ASSERT_TRUE(frame.caller.utm.has_value());
  EXPECT_EQ(frame.caller.utm->origin_easting_m, square->easting_m);
  EXPECT_EQ(frame.caller.utm->origin_northing_m, square->northing_m);
}

TEST(LocalFrameTest, LocalUtmInAnotherZoneConvertsThroughWgs84WithinOneCentimetre) {
  const ResponseFrame frame = ExpectRoundTrip(UtmNearSceneView(18), nullptr);
  ASSERT_TRUE(frame.caller.utm.has_value());
  EXPECT_EQ(frame.caller.utm->utm_zone, 18);
  // Not a translation: zone 18's grid north leans about 3 degrees from zone 17's here.
  double max_turn_rad = 0.0;
  for (const auto& [track, turn] : frame.turn_now) {
    max_turn_rad = std::max(max_turn_rad, std::abs(turn.angle_rad));
  }
  EXPECT_GT(max_turn_rad, 0.05);
}

TEST(LocalFrameTest, ASceneSentInEveryFrameGetsTheSameForecastOnceConvertedBack) {
  FakeRegions regions = BloomfieldRegions();
  for (const CallerView& view : EveryView()) {
    SCOPED_TRACE(view.name);
    ExpectRoundTrip(view, &regions);
  }
}

// A small Bloomfield scene as `request`, in WGS84 at the middle of its box.
v1::PredictRequest BloomfieldWgs84Request() {
  v1::PredictRequest request = PittsburghWgs84Request({-79.952, 40.463});
  request.mutable_scenes(0)->set_city(v1::CITY_UNSPECIFIED);
  request.mutable_scenes(0)->set_region("bloomfield");
  return request;
}

TEST(FrameErrorsTest, ALocalFrameMissingForLocalFramesOrGivenForOthersIsInvalidArgument) {
  v1::PredictRequest request = PittsburghWgs84Request();
  request.mutable_scenes(0)->set_frame(v1::COORDINATE_FRAME_LOCAL_ENU);
  ExpectInvalid(request, "scenes[0].local_frame", "required for LOCAL_ENU and LOCAL_UTM");
  request.mutable_scenes(0)->set_frame(v1::COORDINATE_FRAME_LOCAL_UTM);
  ExpectInvalid(request, "scenes[0].local_frame", "required for LOCAL_ENU and LOCAL_UTM");
  request.mutable_scenes(0)->set_frame(v1::COORDINATE_FRAME_WGS84);
  request.mutable_scenes(0)->mutable_local_frame()->mutable_origin_wgs84()->set_lon_deg(-80.0);
  ExpectInvalid(request, "scenes[0].local_frame", "given for a frame other than");
}

TEST(FrameErrorsTest, AMalformedMgrsOriginOrAZoneOutsideTheGlobeIsInvalidArgument) {
  v1::PredictRequest request = PittsburghWgs84Request();
  v1::Scene* scene = request.mutable_scenes(0);
  scene->set_frame(v1::COORDINATE_FRAME_LOCAL_UTM);
  for (const char* mgrs : {"17TNI", "61TNE", "17T", "hello", "17TNE12345"}) {
    scene->mutable_local_frame()->set_origin_mgrs(mgrs);
    ExpectInvalid(request, "scenes[0].local_frame.origin_mgrs", "");
  }
  scene->mutable_local_frame()->mutable_origin_wgs84()->set_lon_deg(-80.0);
  scene->mutable_local_frame()->mutable_origin_wgs84()->set_lat_deg(40.4);
  scene->mutable_local_frame()->set_utm_zone(61);
  ExpectInvalid(request, "scenes[0].local_frame.utm_zone", "61 is outside");
  scene->mutable_local_frame()->set_utm_zone(-1);
  ExpectInvalid(request, "scenes[0].local_frame.utm_zone", "-1 is outside");
  scene->mutable_local_frame()->mutable_origin_wgs84()->set_lat_deg(91.0);
  scene->mutable_local_frame()->set_utm_zone(0);
  ExpectInvalid(request, "scenes[0].local_frame.origin_wgs84", "");
  // A zone is LOCAL_UTM's with a lat/lon origin only: an MGRS reference names its own.
  scene->mutable_local_frame()->set_origin_mgrs("17TNE");
  scene->mutable_local_frame()->set_utm_zone(17);
  ExpectInvalid(request, "scenes[0].local_frame.utm_zone", "an MGRS origin names its zone");
  scene->set_frame(v1::COORDINATE_FRAME_LOCAL_ENU);
  ExpectInvalid(request, "scenes[0].local_frame.utm_zone", "only LOCAL_UTM has a zone");
}

TEST(FrameErrorsTest, AnUnknownRegionIsInvalidArgumentNamingTheRegionField) {
  FakeRegions regions = BloomfieldRegions();
  v1::PredictRequest request = PittsburghWgs84Request();
  request.mutable_scenes(0)->set_city(v1::CITY_UNSPECIFIED);
  request.mutable_scenes(0)->set_region("nowhere");
  ExpectInvalid(request, "scenes[0].region", "no region named \"nowhere\"", &regions);
  ExpectInvalid(request, "scenes[0].region", "no region named \"nowhere\"", nullptr);
  request.mutable_scenes(0)->set_frame(v1::COORDINATE_FRAME_REGION);
  ExpectInvalid(request, "scenes[0].region", "no region named \"nowhere\"", &regions);
}

TEST(FrameErrorsTest, ACityAndARegionThatDisagreeAreInvalidArgument) {
  v1::PredictRequest request = PittsburghWgs84Request();
  request.mutable_scenes(0)->set_region("MIA");
  ExpectInvalid(request, "scenes[0].region", "\"MIA\" is not the region of city PIT");
  request.mutable_scenes(0)->set_region("PIT");
  EXPECT_TRUE(FromProto(request, nullptr).ok());
}

TEST(FrameErrorsTest, TheAv2CityFrameWithoutACityIsInvalidArgument) {
  v1::PredictRequest request = OneAgentRequest();
  request.mutable_scenes(0)->set_city(v1::CITY_UNSPECIFIED);
  request.mutable_scenes(0)->set_frame(v1::COORDINATE_FRAME_AV2_CITY);
  ExpectInvalid(request, "scenes[0].city", "required for the AV2_CITY frame");
  request.mutable_scenes(0)->set_region("PIT");
  ExpectInvalid(request, "scenes[0].city", "required for the AV2_CITY frame");
}

TEST(FrameErrorsTest, AWgs84StateFarOutsideANamedRegionsBoxIsInvalidArgument) {
  FakeRegions regions = BloomfieldRegions();
  v1::PredictRequest request = BloomfieldWgs84Request();
  std::vector<ResponseFrame> frames;
  ASSERT_TRUE(FromProto(request, &regions, &frames).ok());
  EXPECT_EQ(frames[0].region, "bloomfield");
  v1::AgentState* state = request.mutable_scenes(0)->mutable_agents(1)->mutable_states(7);
  state->set_y(kBloomfieldBox.max_lat_deg + 5'000.0 / 111'320.0);  // 5 km north of the box
  EXPECT_TRUE(FromProto(request, &regions).ok());
  state->set_y(kBloomfieldBox.max_lat_deg + 20'000.0 / 111'320.0);  // 20 km
  ExpectInvalid(request, "scenes[0].agents[1].states[7]", "lon ", &regions);
  const absl::Status status = FromProto(request, &regions).status();
  EXPECT_NE(status.message().find("more than 10 km outside the region bloomfield"),
            std::string::npos)
      << status;
  state->set_y(kBloomfieldBox.min_lat_deg + 0.004);
  state->set_x(kBloomfieldBox.min_lon_deg - 20'000.0 / (111'320.0 * std::cos(40.46 * M_PI / 180)));
  ExpectInvalid(request, "scenes[0].agents[1].states[7]", "lon ", &regions);
}

TEST(FrameErrorsTest, ALocalUtmSceneNoRegionHoldsIsServedInItsOwnGridWithinAnMgrsSquare) {
  v1::PredictRequest request = PittsburghWgs84Request({0.0, 0.0});  // metres near the origin
  v1::Scene* scene = request.mutable_scenes(0);
  scene->set_city(v1::CITY_UNSPECIFIED);
  scene->set_frame(v1::COORDINATE_FRAME_LOCAL_UTM);
  scene->mutable_local_frame()->mutable_origin_wgs84()->set_lon_deg(9.52);
  scene->mutable_local_frame()->mutable_origin_wgs84()->set_lat_deg(47.14);
  std::vector<ResponseFrame> frames;
  absl::StatusOr<std::vector<scene::SceneInput>> served = FromProto(request, nullptr, &frames);
  ASSERT_TRUE(served.ok()) << served.status();
  // No region holds it: the caller's own grid serves it, the states as sent.
  EXPECT_EQ(frames[0].region, "");
  EXPECT_EQ(frames[0].resolution, RegionResolution::kNone);
  EXPECT_EQ((*served)[0].agents[1].history[3].x_m, request.scenes(0).agents(1).states(3).x());
  EXPECT_EQ((*served)[0].agents[1].history[3].y_m, request.scenes(0).agents(1).states(3).y());
  // A whole MGRS square from its corner is within reach; twice that is not.
  scene->mutable_agents(1)->mutable_states(0)->set_y(140'000.0);
  EXPECT_TRUE(FromProto(request, nullptr).ok());
  scene->mutable_agents(1)->mutable_states(0)->set_y(200'000.0);
  ExpectInvalid(request, "scenes[0].agents[1].states[0]", "lon ");
  const std::string message(FromProto(request, nullptr).status().message());
  EXPECT_NE(message.find("km from the origin of the scene's frame"), std::string::npos) << message;
  EXPECT_EQ(message.find("WGS84"), std::string::npos) << message;
  // In WGS84 the hint stays: swapped or misplaced coordinates are the usual cause there.
  v1::PredictRequest wgs84 = PittsburghWgs84Request();
  wgs84.mutable_scenes(0)->mutable_agents(1)->mutable_states(0)->set_y(41.9);
  EXPECT_NE(FromProto(wgs84, nullptr).status().message().find("(WGS84: x longitude, y latitude)"),
            std::string::npos);
}

absl::Status SettleSession(const v1::Scene& open, map::RegionDirectory* regions,
                           scene::SceneInput* settings, ResponseFrame* frame) {
  CallerFrame caller;
  HIVT_ASSIGN_OR_RETURN(*settings, SceneSettingsFromProto(open, "open.scene", &caller));
  return SettleSessionFrame("open.scene", caller, regions, settings, frame);
}

TEST(SessionFrameTest, AWgs84SessionWithoutCityOrRegionIsRefusedNamingTheRegion) {
  FakeRegions regions = BloomfieldRegions();
  v1::Scene open;
  open.set_scene_id("session");
  open.set_frame(v1::COORDINATE_FRAME_WGS84);
  scene::SceneInput settings;
  ResponseFrame frame;
  const absl::Status status = SettleSession(open, &regions, &settings, &frame);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
  EXPECT_NE(status.message().find("open.scene.region: "), std::string::npos) << status;
  open.set_region("bloomfield");
  ASSERT_TRUE(SettleSession(open, &regions, &settings, &frame).ok());
  EXPECT_EQ(frame.region, "bloomfield");
}

TEST(SessionFrameTest, ALocalEnuSessionIsServedInTheRegionHoldingItsOrigin) {
  FakeRegions regions = BloomfieldRegions();
  const geo::LonLat origin{-79.950, 40.461};
  v1::Scene open;
  open.set_scene_id("session");
  open.set_frame(v1::COORDINATE_FRAME_LOCAL_ENU);
  open.mutable_local_frame()->mutable_origin_wgs84()->set_lon_deg(origin.lon_deg);
  open.mutable_local_frame()->mutable_origin_wgs84()->set_lat_deg(origin.lat_deg);
  scene::SceneInput settings;
  ResponseFrame frame;
  ASSERT_TRUE(SettleSession(open, &regions, &settings, &frame).ok());
  EXPECT_EQ(frame.region, "bloomfield");
  EXPECT_EQ(settings.region, "bloomfield");
  EXPECT_EQ(frame.core.origin_easting_m, BloomfieldFrame().origin_easting_m);
  // A state at the plane's origin lands on the origin's place in Bloomfield's frame.
  scene::AgentInput agent;
  agent.track_id = "a";
  agent.history.push_back(scene::AgentState{});
  agent.history[0].valid = true;
  agent.history[0].heading_rad = 0.0;
  settings.agents.push_back(agent);
  ASSERT_TRUE(StatesToSessionFrame("frame", &regions, &settings, &frame).ok());
  std::unique_ptr<geo::CityFrame> bloomfield = *geo::CityFrame::Create(BloomfieldFrame());
  const geo::CityPoint expected = *bloomfield->ToCity(origin);
  EXPECT_LT(std::hypot(settings.agents[0].history[0].x_m - expected.x_m,
                       settings.agents[0].history[0].y_m - expected.y_m),
            0.01);
  EXPECT_EQ(frame.turn_now.count("a"), 1u);

  // Outside every region: a frame made around the origin, no region.
  open.mutable_local_frame()->mutable_origin_wgs84()->set_lon_deg(-79.80);
  scene::SceneInput elsewhere;
  ResponseFrame made;
  ASSERT_TRUE(SettleSession(open, &regions, &elsewhere, &made).ok());
  EXPECT_EQ(made.region, "");
  EXPECT_EQ(made.core.utm_zone, 17);
}

}  // namespace
}  // namespace hivt::service

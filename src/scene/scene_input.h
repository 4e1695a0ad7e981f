// SceneInput / SceneForecast: the plain request and answer types the core speaks. Field names
// mirror hivt.v1 (proto/hivt/v1/scene.proto, forecast.proto); the service layer translates.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "geo/city_frame.h"

namespace hivt::map {
struct HdMap;
}  // namespace hivt::map

namespace hivt::scene {

inline constexpr int kHistorySteps = 50;            // 5 s at 10 Hz; the last slot is "now"
inline constexpr int kNowStep = kHistorySteps - 1;  // "now": the last history slot (49)
inline constexpr int kFutureSteps = 60;             // 6 s at 10 Hz
inline constexpr int kMaxModes = 6;

// The six Argoverse 2 cities, each with its own city frame.
enum class City { kAustin, kDearborn, kMiami, kPaloAlto, kPittsburgh, kWashingtonDc };
inline constexpr int kNumCities = 6;

// The AV2 object types; the enum value is the model's class input index
// (docs/spec/preprocessing.md 2.2).
enum class ObjectType {
  kVehicle = 0,
  kPedestrian = 1,
  kMotorcyclist = 2,
  kCyclist = 3,
  kBus = 4,
  kStatic = 5,
  kBackground = 6,
  kConstruction = 7,
  kRiderlessBicycle = 8,
  kUnknown = 9,
};
inline constexpr int kNumObjectTypes = 10;

// The agent's part in the scene (AV2 object_category 3 focal, 2 scored; the ego vehicle).
enum class AgentRole { kOther, kFocal, kScored, kAv };

// kLanelet2: a Lanelet2 map (inline or preloaded by name), served like an HD map.
enum class MapSource { kHd, kOsm, kNone, kAuto, kLanelet2 };

// Which agents the caller wants forecast.
enum class AgentSelection { kAll, kScored, kFocal };

struct AgentState {
  bool valid = false;
  double x_m = 0.0;  // city frame
  double y_m = 0.0;
  std::optional<double> heading_rad;  // city frame, counter-clockwise from +x
  std::optional<double> velocity_x_mps;
  std::optional<double> velocity_y_mps;
};

struct AgentInput {
  std::string track_id;
  ObjectType object_type = ObjectType::kUnknown;
  AgentRole role = AgentRole::kOther;
  // At most kHistorySteps states at 10 Hz, right-aligned: history.back() is "now" (kNowStep).
  std::vector<AgentState> history;
};

// serving/hivt_predictor.cc WithoutInlineMap copies every field but the inline maps' bytes: keep it
// in step.
struct SceneInput {
  std::string scene_id;
  // The AV2 city the scene is in, when it is in one: its states are then in that city's frame.
  std::optional<City> city;
  // The region whose frame the states are in and whose OSM lanes serve it: the city's code for an
  // AV2 city, a configured region's name, or empty when no region holds the scene (no OSM rung).
  std::string region;
  MapSource map_source = MapSource::kAuto;
  std::vector<AgentInput> agents;
  std::string hd_map_json;  // an inline AV2 log map archive, or empty
  std::string hd_map_id;    // a map the server holds, or empty
  // "sha256:<64 hex>" of an inline map sent before (HdMap.content_id): NOT_FOUND when not held,
  // never a fallback. Empty when not given.
  std::string hd_map_content_id;
  // A session's HD map, parsed once at its open and held by the session (so the store may evict
  // it meanwhile), with its id ("sha256:<hex>" or the log id). Set by the service only; takes the
  // place of the three fields above.
  std::shared_ptr<const map::HdMap> hd_map_pinned;
  std::string hd_map_pinned_id;
  // A Lanelet2 map (Scene.lanelet2_map), at most one of: the bytes of a whole .osm file, the name
  // of a map the server preloads, the content id ("sha256:<64 hex>") of bytes sent before.
  std::string lanelet2_xml;
  std::string lanelet2_name;
  std::string lanelet2_content_id;
  // The scene's core frame as the edge settled it (service/frames.h), in which an inline Lanelet2
  // map is built. Unset for scenes made in the core, which are in their city's frame.
  std::optional<geo::CityFrameParams> frame;
  int horizon_steps = kFutureSteps;
  int num_modes = kMaxModes;
  AgentSelection predict = AgentSelection::kAll;
};

struct ForecastMode {
  double probability = 0.0;
  std::vector<std::array<double, 2>> points_m;  // city frame, one per future step
  std::vector<std::array<double, 2>> scales_m;  // Laplace scale along / left of heading_rad
  uint32_t mode_id = 0;  // sessions: the hypothesis's stable id (>= 1); 0 in Predict
};

struct AgentForecast {
  std::string track_id;
  double heading_rad = 0.0;         // city-frame heading the scales are expressed along
  std::vector<ForecastMode> modes;  // ranked, most probable first; probabilities sum to 1
};

// Seconds per stage of one scene (or, summed, of one request).
struct StageTimings {
  double validate_s = 0.0;
  double map_lookup_s = 0.0;
  double preprocess_s = 0.0;
  double queue_s = 0.0;
  double model_s = 0.0;
  double postprocess_s = 0.0;
  double total_s = 0.0;
};

// The model whose trajectories a forecast holds, as GetModelInfo lists it.
struct ModelRef {
  std::string name;
  std::string version;
  bool trained = false;
};

// The map a forecast used, as fields (SceneForecast::map_version is its one-line form).
struct MapUsed {
  MapSource source = MapSource::kNone;
  std::string name;        // OSM region name or HD log map id; empty for an inline map
  int64_t version = 0;     // OSM region version; 0 for HD
  std::string content_id;  // "sha256:<64 hex>" of an inline HD map; empty otherwise
};

struct SceneForecast {
  std::string scene_id;
  ModelRef model;
  MapUsed map;
  MapSource map_source_used = MapSource::kNone;
  bool fallback = false;
  std::string fallback_reason;
  std::string map_version;  // "hd:<log id>", "osm:<region>@<version> sha256:<12 hex>", or empty
  int lane_segments = 0;    // lane segments within the receptive field that the model saw
  std::vector<AgentForecast> agents;
  std::vector<std::string> not_forecast_track_ids;  // context-only or not observed now
  StageTimings timings;
};

// Lower-case names as Argoverse 2 writes them ("vehicle", "riderless_bicycle") and back.
std::string_view ObjectTypeName(ObjectType type);
std::optional<ObjectType> ObjectTypeFromName(std::string_view name);
// AV2 city codes ("ATX", "PIT", ...) and the scenario files' names ("austin", "pittsburgh", ...).
std::string_view CityCode(City city);
std::string_view CityName(City city);
std::optional<City> CityFromCodeOrName(std::string_view code_or_name);
// "hd", "osm", "none", "auto", "lanelet2" and back; nullopt for any other name.
std::string_view MapSourceName(MapSource source);
std::optional<MapSource> MapSourceFromName(std::string_view name);

}  // namespace hivt::scene

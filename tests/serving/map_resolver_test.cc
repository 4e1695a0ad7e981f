// The map ladder: which lanes a scene gets for the map source it asks for, under each policy.
#include "serving/map_resolver.h"

#include <string>
#include <vector>

#include <absl/strings/match.h>
#include <absl/strings/str_cat.h>
#include <gtest/gtest.h>

#include "common/sha256.h"
#include "geo/city_frame.h"
#include "map/hd_map_loader.h"
#include "map/hd_map_store.h"
#include "map/lane_index.h"
#include "map/lanelet2_map.h"
#include "map/region_cache.h"

namespace hivt::serving {
namespace {

constexpr char kMapJson[] = R"({"lane_segments": {"7": {"id": 7, "is_intersection": false,
    "left_lane_boundary": [{"x": 0, "y": 1, "z": 0}, {"x": 20, "y": 1, "z": 0}],
    "right_lane_boundary": [{"x": 0, "y": -1, "z": 0}, {"x": 20, "y": -1, "z": 0}]}}})";

std::shared_ptr<const map::MapRegion> MakeRegion() {
  map::LanePolyline lane;
  lane.id = 1;
  lane.points_city_m = {{0.0, 0.0}, {30.0, 0.0}};
  lane.segment_is_intersection = {0};
  auto region = std::make_shared<map::MapRegion>();
  region->name = "PIT";
  region->version = 3;
  region->source_sha256 = "0123456789abcdef";
  region->index = *map::LaneIndex::Build({lane});
  return region;
}

class MapResolverTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<std::unique_ptr<map::HdMapStore>> store = map::HdMapStore::Create({});
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = *std::move(store);
    ASSERT_TRUE(store_->Insert(kMapJson, "log-1").ok());
    scene_.scene_id = "s";
    scene_.city = scene::City::kPittsburgh;
  }

  // A region cache stand-in answering `status` (OK: the region).
  static OsmRegionLookup Regions(const absl::Status& status = absl::OkStatus()) {
    return [status](const std::string&,
                    absl::Time) -> absl::StatusOr<std::shared_ptr<const map::MapRegion>> {
      if (!status.ok()) return status;
      return MakeRegion();
    };
  }

  std::unique_ptr<map::HdMapStore> store_;
  scene::SceneInput scene_;
};

class RecordingObserver : public InlineMapObserver {
 public:
  void OnInlineMapCheck(scene::MapSource, InlineMapCheck result) override {
    checks.push_back(result);
  }
  std::vector<InlineMapCheck> checks;
};

const std::string kNeverSentContentId = "sha256:" + std::string(64, '0');

TEST_F(MapResolverTest, AnHdSceneGetsItsPreloadedOrInlineMap) {
  MapResolver resolver({}, *store_, Regions());
  scene_.map_source = scene::MapSource::kHd;
  scene_.hd_map_id = "log-1";
  absl::StatusOr<ResolvedMap> resolved = resolver.Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(resolved.ok()) << resolved.status();
  EXPECT_EQ(resolved->source, scene::MapSource::kHd);
  EXPECT_EQ(resolved->version, "hd:log-1");
  ASSERT_NE(resolved->lanes, nullptr);
  EXPECT_FALSE(resolved->lanes->LaneSegmentsNear({{0.0, 0.0}}, 1e9)->empty());
  EXPECT_NE(resolved->keep_alive, nullptr);
  EXPECT_TRUE(resolved->fallback_reason.empty());

  scene_.hd_map_id.clear();
  scene_.hd_map_json = kMapJson;
  resolved = resolver.Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(resolved.ok()) << resolved.status();
  EXPECT_EQ(resolved->source, scene::MapSource::kHd);
}

TEST_F(MapResolverTest, AnInlineMapIsNamedByItsContentIdAndFoundByItAgain) {
  MapResolver resolver({}, *store_, Regions());
  scene_.map_source = scene::MapSource::kHd;
  scene_.hd_map_json = kMapJson;
  absl::StatusOr<ResolvedMap> inline_map = resolver.Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(inline_map.ok()) << inline_map.status();
  const std::string content_id = map::HdMapStore::ContentKey(kMapJson);
  EXPECT_EQ(inline_map->version, "hd:" + content_id);
  EXPECT_EQ(inline_map->used.source, scene::MapSource::kHd);
  EXPECT_EQ(inline_map->used.name, "");
  EXPECT_EQ(inline_map->used.version, 0);
  EXPECT_EQ(inline_map->used.content_id, content_id);

  scene_.hd_map_json.clear();
  scene_.hd_map_content_id = content_id;
  absl::StatusOr<ResolvedMap> by_id = resolver.Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(by_id.ok()) << by_id.status();
  EXPECT_EQ(by_id->lanes, inline_map->lanes) << "not the map the inline bytes were parsed into";
  EXPECT_EQ(by_id->version, inline_map->version);
  EXPECT_EQ(by_id->used.content_id, content_id);
  EXPECT_TRUE(by_id->fallback_reason.empty());
}

TEST_F(MapResolverTest, AContentIdNotHeldIsNotFoundAskingForTheMapUnderEveryPolicy) {
  scene_.hd_map_content_id = kNeverSentContentId;
  for (const MissingMapPolicy on_missing :
       {MissingMapPolicy::kFallback, MissingMapPolicy::kFailedPrecondition}) {
    for (const scene::MapSource source : {scene::MapSource::kHd, scene::MapSource::kAuto}) {
      MapPolicy policy;
      policy.on_missing_map = on_missing;
      scene_.map_source = source;
      const absl::Status status =
          MapResolver(policy, *store_, Regions()).Resolve(scene_, absl::InfiniteFuture()).status();
      EXPECT_EQ(status.code(), absl::StatusCode::kNotFound);
      EXPECT_EQ(status.message(), "map_unavailable: hd_map.content_id: " + kNeverSentContentId +
                                      " not held; send the map inline");
    }
  }
}

TEST_F(MapResolverTest, AMalformedContentIdIsInvalidArgumentNamingTheField) {
  scene_.map_source = scene::MapSource::kHd;
  scene_.hd_map_content_id = "sha256:ABC";
  const absl::Status status =
      MapResolver({}, *store_, Regions()).Resolve(scene_, absl::InfiniteFuture()).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(absl::StartsWith(status.message(), "invalid_map: hd_map.content_id: ")) << status;
  EXPECT_EQ(MapField(scene_, scene::MapSource::kHd), "hd_map.content_id");
}

TEST_F(MapResolverTest, ASessionsPinnedMapIsUsedAsIsWithoutTheStore) {
  absl::StatusOr<map::HdMap> parsed = map::ParseHdMapJson(kMapJson);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  auto pinned = std::make_shared<const map::HdMap>(*std::move(parsed));
  const map::HdMapStore::Stats before = store_->GetStats();
  scene_.map_source = scene::MapSource::kHd;
  scene_.hd_map_pinned = pinned;
  scene_.hd_map_pinned_id = map::HdMapStore::ContentKey(kMapJson);
  scene_.hd_map_content_id = kNeverSentContentId;  // the pinned map takes its place
  MapResolver resolver({}, *store_, Regions());
  absl::StatusOr<ResolvedMap> resolved = resolver.Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(resolved.ok()) << resolved.status();
  EXPECT_EQ(resolved->lanes, &pinned->index);
  EXPECT_EQ(resolved->version, "hd:" + scene_.hd_map_pinned_id);
  EXPECT_EQ(resolved->used.content_id, scene_.hd_map_pinned_id);
  EXPECT_EQ(resolved->used.name, "");
  EXPECT_EQ(store_->GetStats().num_maps, before.num_maps);
  EXPECT_EQ(store_->GetStats().inline_digests, before.inline_digests);

  scene_.hd_map_pinned_id = "log-9";  // pinned from a preloaded map
  resolved = resolver.Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(resolved.ok()) << resolved.status();
  EXPECT_EQ(resolved->used.name, "log-9");
  EXPECT_EQ(resolved->used.content_id, "");
}

TEST_F(MapResolverTest, SaysWhichMapEachRungUsedAsFields) {
  scene_.map_source = scene::MapSource::kHd;
  scene_.hd_map_id = "log-1";
  absl::StatusOr<ResolvedMap> preloaded =
      MapResolver({}, *store_, Regions()).Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(preloaded.ok()) << preloaded.status();
  EXPECT_EQ(preloaded->used.source, scene::MapSource::kHd);
  EXPECT_EQ(preloaded->used.name, "log-1");
  EXPECT_EQ(preloaded->used.version, 0);
  EXPECT_EQ(preloaded->used.content_id, "");

  scene_.map_source = scene::MapSource::kOsm;
  absl::StatusOr<ResolvedMap> osm =
      MapResolver({}, *store_, Regions()).Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(osm.ok()) << osm.status();
  EXPECT_EQ(osm->used.source, scene::MapSource::kOsm);
  EXPECT_EQ(osm->used.name, "PIT");
  EXPECT_EQ(osm->used.version, 3);
  EXPECT_EQ(osm->used.content_id, "");

  scene_.map_source = scene::MapSource::kNone;
  absl::StatusOr<ResolvedMap> none =
      MapResolver({}, *store_, Regions()).Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(none.ok()) << none.status();
  EXPECT_EQ(none->used.source, scene::MapSource::kNone);
  EXPECT_EQ(none->used.name, "");
  EXPECT_EQ(none->used.content_id, "");
}

TEST_F(MapResolverTest, TellsTheObserverHowEachInlineMapOrContentIdWasAnswered) {
  RecordingObserver observer;
  MapResolver resolver({}, *store_, Regions(), &observer);
  scene_.map_source = scene::MapSource::kHd;
  scene_.hd_map_json = kMapJson;
  ASSERT_TRUE(resolver.Resolve(scene_, absl::InfiniteFuture()).ok());
  ASSERT_TRUE(resolver.Resolve(scene_, absl::InfiniteFuture()).ok());
  scene_.hd_map_json.clear();
  scene_.hd_map_content_id = map::HdMapStore::ContentKey(kMapJson);
  ASSERT_TRUE(resolver.Resolve(scene_, absl::InfiniteFuture()).ok());
  scene_.hd_map_content_id = kNeverSentContentId;
  ASSERT_FALSE(resolver.Resolve(scene_, absl::InfiniteFuture()).ok());
  scene_.hd_map_content_id.clear();
  scene_.hd_map_id = "log-1";  // a named map: no check
  ASSERT_TRUE(resolver.Resolve(scene_, absl::InfiniteFuture()).ok());
  EXPECT_EQ(observer.checks,
            (std::vector<InlineMapCheck>{InlineMapCheck::kParsed, InlineMapCheck::kSame,
                                         InlineMapCheck::kSame, InlineMapCheck::kNotFound}));
}

TEST_F(MapResolverTest, AMissingHdMapFallsToOsmThenToNoneAndSaysWhy) {
  scene_.map_source = scene::MapSource::kHd;
  scene_.hd_map_id = "no-such-log";
  absl::StatusOr<ResolvedMap> to_osm =
      MapResolver({}, *store_, Regions()).Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(to_osm.ok()) << to_osm.status();
  EXPECT_EQ(to_osm->source, scene::MapSource::kOsm);
  EXPECT_EQ(to_osm->version, "osm:PIT@3 sha256:0123456789ab");
  EXPECT_TRUE(absl::StartsWith(to_osm->fallback_reason, "HD map unavailable: "))
      << to_osm->fallback_reason;
  EXPECT_TRUE(absl::EndsWith(to_osm->fallback_reason, "; used osm")) << to_osm->fallback_reason;

  absl::StatusOr<ResolvedMap> to_none =
      MapResolver({}, *store_, Regions(absl::NotFoundError("no region")))
          .Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(to_none.ok()) << to_none.status();
  EXPECT_EQ(to_none->source, scene::MapSource::kNone);
  EXPECT_EQ(to_none->lanes, nullptr);
  EXPECT_TRUE(absl::EndsWith(to_none->fallback_reason, "; used none")) << to_none->fallback_reason;
}

TEST_F(MapResolverTest, AutoTakesTheBestMapWithoutAFallbackFlag) {
  scene_.map_source = scene::MapSource::kAuto;
  absl::StatusOr<ResolvedMap> resolved =
      MapResolver({}, *store_, Regions()).Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(resolved.ok()) << resolved.status();
  EXPECT_EQ(resolved->source, scene::MapSource::kOsm) << "no HD map sent: OSM";
  EXPECT_TRUE(resolved->fallback_reason.empty());
}

TEST_F(MapResolverTest, OnMissingMapFailAnswersFailedPreconditionNamingTheMap) {
  MapPolicy policy;
  policy.on_missing_map = MissingMapPolicy::kFailedPrecondition;
  scene_.map_source = scene::MapSource::kHd;
  scene_.hd_map_id = "no-such-log";
  const absl::Status status =
      MapResolver(policy, *store_, Regions()).Resolve(scene_, absl::InfiniteFuture()).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_TRUE(absl::StartsWith(status.message(), "map_unavailable: hd_map: HD map unavailable"))
      << status;
}

TEST_F(MapResolverTest, ALoadingRegionIsUnavailableOrSkippedAsConfigured) {
  scene_.map_source = scene::MapSource::kOsm;
  const OsmRegionLookup loading = Regions(absl::UnavailableError("PIT is loading"));
  MapPolicy policy;
  policy.while_osm_loading = WhileOsmLoading::kUnavailable;
  const absl::Status status =
      MapResolver(policy, *store_, loading).Resolve(scene_, absl::InfiniteFuture()).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(status.message(), "map_unavailable: map_source: PIT is loading");

  policy.while_osm_loading = WhileOsmLoading::kFallback;
  absl::StatusOr<ResolvedMap> resolved =
      MapResolver(policy, *store_, loading).Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(resolved.ok()) << resolved.status();
  EXPECT_EQ(resolved->source, scene::MapSource::kNone);
  EXPECT_FALSE(resolved->fallback_reason.empty());
}

TEST_F(MapResolverTest, ABrokenInlineMapIsInvalidArgumentNamingTheSceneField) {
  scene_.map_source = scene::MapSource::kHd;
  scene_.hd_map_json = R"({"lane_segments": {"3": {"is_intersection": false}}})";
  const absl::Status status =
      MapResolver({}, *store_, Regions()).Resolve(scene_, absl::InfiniteFuture()).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(status.message(),
            "invalid_map: hd_map.av2_map_json: lane_segments[\"3\"].left_lane_boundary: missing");
}

// A one-lanelet Lanelet2 map in the PIT frame: its nodes carry their PIT-frame coordinates
// (city_frame, as converted AV2 maps do), so its lanes there are exact; lat / lon near the origin.
std::string Lanelet2Xml(double length_m = 20.0) {
  std::string xml = "<?xml version='1.0'?>\n<osm version='0.6'>\n";
  const double xs[] = {0.0, length_m, 0.0, length_m};
  const double ys[] = {1.0, 1.0, -1.0, -1.0};
  for (int n = 0; n < 4; ++n) {
    absl::StrAppend(&xml, "<node id='", n + 1, "' lat='40.44' lon='-80.0'><tag k='local_x' v='",
                    xs[n], "'/><tag k='local_y' v='", ys[n],
                    "'/><tag k='city_frame' v='PIT'/></node>\n");
  }
  absl::StrAppend(&xml,
                  "<way id='1'><nd ref='1'/><nd ref='2'/></way>\n<way id='2'><nd ref='3'/><nd "
                  "ref='4'/></way>\n<relation id='7'><member type='way' ref='1' role='left'/>"
                  "<member type='way' ref='2' role='right'/><tag k='type' v='lanelet'/>"
                  "<tag k='subtype' v='road'/></relation>\n</osm>\n");
  return xml;
}

// A preloaded Lanelet2 map stand-in: the map `name` in `frame`, or `status`.
Lanelet2Maps Preloaded(const geo::CityFrameParams& frame,
                       const absl::Status& status = absl::OkStatus()) {
  Lanelet2Maps maps;
  maps.preloaded = [frame, status](
                       const std::string& name,
                       absl::Time) -> absl::StatusOr<std::shared_ptr<const map::MapRegion>> {
    if (!status.ok()) return status;
    absl::StatusOr<map::Lanelet2Map> parsed = map::ParseLanelet2Map(Lanelet2Xml(), frame);
    if (!parsed.ok()) return parsed.status();
    auto region = std::make_shared<map::MapRegion>();
    region->name = name;
    region->frame = frame;
    region->version = 2;
    region->source_sha256 = Sha256Hex(Lanelet2Xml());
    region->index = std::move(parsed->lanes.index);
    return region;
  };
  return maps;
}

geo::CityFrameParams Pittsburgh() { return *geo::FindAv2CityFrame("PIT"); }

TEST_F(MapResolverTest, AnInlineLanelet2MapIsBuiltInTheScenesFrameAndFoundByItsContentId) {
  RecordingObserver observer;
  MapResolver resolver({}, *store_, Regions(), &observer);
  scene_.map_source = scene::MapSource::kLanelet2;
  scene_.lanelet2_xml = Lanelet2Xml();
  absl::StatusOr<ResolvedMap> inline_map = resolver.Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(inline_map.ok()) << inline_map.status();
  const std::string content_id = map::HdMapStore::ContentKey(scene_.lanelet2_xml);
  EXPECT_EQ(inline_map->source, scene::MapSource::kLanelet2);
  EXPECT_EQ(inline_map->version, "lanelet2:" + content_id);
  EXPECT_EQ(inline_map->used.source, scene::MapSource::kLanelet2);
  EXPECT_EQ(inline_map->used.content_id, content_id);
  EXPECT_TRUE(inline_map->fallback_reason.empty());
  // The city frame's own coordinates: the lane runs from x = 0 to 20 along y = 0.
  absl::StatusOr<std::vector<map::LaneSegment>> lanes =
      inline_map->lanes->LaneSegmentsNear({{10.0, 0.0}}, 50.0);
  ASSERT_TRUE(lanes.ok());
  ASSERT_EQ(lanes->size(), 9u);
  EXPECT_EQ(lanes->front().polyline_id, 7);
  EXPECT_EQ(lanes->front().start_city_m.x_m, 0.0);
  EXPECT_EQ(lanes->back().end_city_m.x_m, 20.0);
  EXPECT_EQ(lanes->back().end_city_m.y_m, 0.0);

  // The same bytes again: recognised, not parsed; then by content id.
  ASSERT_TRUE(resolver.Resolve(scene_, absl::InfiniteFuture()).ok());
  scene_.lanelet2_xml.clear();
  scene_.lanelet2_content_id = content_id;
  absl::StatusOr<ResolvedMap> by_id = resolver.Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(by_id.ok()) << by_id.status();
  EXPECT_EQ(by_id->lanes, inline_map->lanes);
  EXPECT_EQ(by_id->used.content_id, content_id);
  EXPECT_EQ(observer.checks,
            (std::vector<InlineMapCheck>{InlineMapCheck::kParsed, InlineMapCheck::kSame,
                                         InlineMapCheck::kSame}));

  // Built in another frame, the same content id is another map: not held there.
  scene_.frame = *geo::FindAv2CityFrame("MIA");
  const absl::Status elsewhere = resolver.Resolve(scene_, absl::InfiniteFuture()).status();
  EXPECT_EQ(elsewhere.code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(elsewhere.message(), "map_unavailable: lanelet2_map.content_id: " + content_id +
                                     " not held; send the map inline");
  // And as an AV2 content id it is not held either: the formats keep their own keys.
  scene_.frame.reset();
  scene_.lanelet2_content_id.clear();
  scene_.map_source = scene::MapSource::kHd;
  scene_.hd_map_content_id = content_id;
  EXPECT_EQ(resolver.Resolve(scene_, absl::InfiniteFuture()).status().code(),
            absl::StatusCode::kNotFound);
}

TEST_F(MapResolverTest, APreloadedLanelet2MapServesScenesInItsRegionsFrameOnly) {
  MapResolver resolver({}, *store_, Regions(), nullptr, Preloaded(Pittsburgh()));
  scene_.map_source = scene::MapSource::kLanelet2;
  scene_.lanelet2_name = "bloomfield";
  absl::StatusOr<ResolvedMap> resolved = resolver.Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(resolved.ok()) << resolved.status();
  EXPECT_EQ(resolved->source, scene::MapSource::kLanelet2);
  EXPECT_TRUE(absl::StartsWith(resolved->version, "lanelet2:bloomfield@2 sha256:"))
      << resolved->version;
  EXPECT_EQ(resolved->version.size(), std::string("lanelet2:bloomfield@2 sha256:").size() + 12);
  EXPECT_EQ(resolved->used.name, "bloomfield");
  EXPECT_EQ(resolved->used.version, 2);
  EXPECT_EQ(MapField(scene_, scene::MapSource::kLanelet2), "lanelet2_map.name");

  scene_.frame = *geo::FindAv2CityFrame("MIA");
  const absl::Status status = resolver.Resolve(scene_, absl::InfiniteFuture()).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(absl::StartsWith(status.message(),
                               "invalid_map: lanelet2_map.name: map \"bloomfield\" is built in "))
      << status;

  // Still loading: unavailable (while_loading wait, at the deadline) unless it falls back.
  scene_.frame.reset();
  const absl::Status loading =
      MapResolver({}, *store_, Regions(), nullptr,
                  Preloaded(Pittsburgh(), absl::UnavailableError("bloomfield is loading")))
          .Resolve(scene_, absl::InfiniteFuture())
          .status();
  EXPECT_EQ(loading.code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(loading.message(), "map_unavailable: lanelet2_map.name: bloomfield is loading");
}

TEST_F(MapResolverTest, TheLadderRunsHdThenLanelet2ThenOsm) {
  MapResolver resolver({}, *store_, Regions(), nullptr, Preloaded(Pittsburgh()));
  // AUTO with both: HD, unflagged.
  scene_.map_source = scene::MapSource::kAuto;
  scene_.hd_map_id = "log-1";
  scene_.lanelet2_name = "bloomfield";
  absl::StatusOr<ResolvedMap> both = resolver.Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(both.ok()) << both.status();
  EXPECT_EQ(both->source, scene::MapSource::kHd);
  // AUTO with a Lanelet2 map only: Lanelet2, unflagged.
  scene_.hd_map_id.clear();
  absl::StatusOr<ResolvedMap> lanelet2 = resolver.Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(lanelet2.ok()) << lanelet2.status();
  EXPECT_EQ(lanelet2->source, scene::MapSource::kLanelet2);
  EXPECT_TRUE(lanelet2->fallback_reason.empty());
  // HD asked for and missing: the Lanelet2 map, flagged.
  scene_.map_source = scene::MapSource::kHd;
  scene_.hd_map_id = "no-such-log";
  absl::StatusOr<ResolvedMap> from_hd = resolver.Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(from_hd.ok()) << from_hd.status();
  EXPECT_EQ(from_hd->source, scene::MapSource::kLanelet2);
  EXPECT_TRUE(absl::StartsWith(from_hd->fallback_reason, "HD map unavailable: "));
  EXPECT_TRUE(absl::EndsWith(from_hd->fallback_reason, "; used lanelet2"))
      << from_hd->fallback_reason;
  // Lanelet2 asked for and missing: OSM, flagged with why.
  scene_.hd_map_id.clear();
  scene_.map_source = scene::MapSource::kLanelet2;
  absl::StatusOr<ResolvedMap> to_osm =
      MapResolver({}, *store_, Regions(), nullptr,
                  Preloaded(Pittsburgh(), absl::NotFoundError("no map named bloomfield")))
          .Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(to_osm.ok()) << to_osm.status();
  EXPECT_EQ(to_osm->source, scene::MapSource::kOsm);
  EXPECT_EQ(to_osm->fallback_reason, "Lanelet2 map unavailable: no map named bloomfield; used osm");
  // Under on_missing_map fail: FAILED_PRECONDITION naming the Lanelet2 map.
  MapPolicy fail;
  fail.on_missing_map = MissingMapPolicy::kFailedPrecondition;
  const absl::Status failed =
      MapResolver(fail, *store_, Regions(), nullptr,
                  Preloaded(Pittsburgh(), absl::NotFoundError("no map named bloomfield")))
          .Resolve(scene_, absl::InfiniteFuture())
          .status();
  EXPECT_EQ(failed.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(failed.message(),
            "map_unavailable: lanelet2_map: Lanelet2 map unavailable: no map named bloomfield");
  // A Lanelet2 request without any Lanelet2 map falls through to OSM too.
  scene_.lanelet2_name.clear();
  absl::StatusOr<ResolvedMap> without = resolver.Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(without.ok()) << without.status();
  EXPECT_EQ(without->source, scene::MapSource::kOsm);
  EXPECT_TRUE(absl::StrContains(without->fallback_reason, "the scene carries no Lanelet2 map"));
}

TEST_F(MapResolverTest, ABrokenInlineLanelet2MapIsInvalidArgumentNamingTheElement) {
  scene_.map_source = scene::MapSource::kAuto;
  std::string xml = Lanelet2Xml();
  xml.replace(xml.find("ref='2' role='right'"), 7, "ref='99'");
  scene_.lanelet2_xml = xml;
  const absl::Status status =
      MapResolver({}, *store_, Regions()).Resolve(scene_, absl::InfiniteFuture()).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(status.message(),
            "invalid_map: lanelet2_map.osm_xml: relation 7: member way 99 is not in the file");
}

}  // namespace
}  // namespace hivt::serving

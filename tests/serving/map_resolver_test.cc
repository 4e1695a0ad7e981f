// The map ladder: which lanes a scene gets for the map source it asks for, under each policy.
#include "serving/map_resolver.h"

#include <string>
#include <vector>

#include <absl/strings/match.h>
#include <gtest/gtest.h>

#include "map/hd_map_loader.h"
#include "map/hd_map_store.h"
#include "map/lane_index.h"
#include "map/region_cache.h"

namespace hivt::serving {
namespace {

constexpr char kMapJson[] = R"({"lane_segments": {"7": {"id": 7, "is_intersection": false,
    "left_lane_boundary": [{"x": 0, "y": 1, "z": 0}, {"x": 20, "y": 1, "z": 0}],
    "right_lane_boundary": [{"x": 0, "y": -1, "z": 0}, {"x": 20, "y": -1, "z": 0}]}}})";

std::shared_ptr<const map::OsmRegion> MakeRegion() {
  map::LanePolyline lane;
  lane.id = 1;
  lane.points_city_m = {{0.0, 0.0}, {30.0, 0.0}};
  lane.segment_is_intersection = {0};
  auto region = std::make_shared<map::OsmRegion>();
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
                    absl::Time) -> absl::StatusOr<std::shared_ptr<const map::OsmRegion>> {
      if (!status.ok()) return status;
      return MakeRegion();
    };
  }

  std::unique_ptr<map::HdMapStore> store_;
  scene::SceneInput scene_;
};

class RecordingObserver : public InlineMapObserver {
 public:
  void OnInlineMapCheck(InlineMapCheck result) override { checks.push_back(result); }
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

}  // namespace
}  // namespace hivt::serving

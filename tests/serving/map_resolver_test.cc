// The map ladder: which lanes a scene gets for the map source it asks for, under each policy.
#include "serving/map_resolver.h"

#include <absl/strings/match.h>
#include <gtest/gtest.h>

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
  region->city_code = "PIT";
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
    return
        [status](scene::City, absl::Time) -> absl::StatusOr<std::shared_ptr<const map::OsmRegion>> {
          if (!status.ok()) return status;
          return MakeRegion();
        };
  }

  std::unique_ptr<map::HdMapStore> store_;
  scene::SceneInput scene_;
};

TEST_F(MapResolverTest, AnHdSceneGetsItsPreloadedOrInlineMap) {
  MapResolver resolver({}, *store_, Regions());
  scene_.map_source = scene::MapSource::kHd;
  scene_.hd_map_id = "log-1";
  absl::StatusOr<ResolvedMap> resolved = resolver.Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(resolved.ok()) << resolved.status();
  EXPECT_EQ(resolved->source, scene::MapSource::kHd);
  EXPECT_EQ(resolved->version, "hd:log-1");
  ASSERT_NE(resolved->lanes, nullptr);
  EXPECT_GT(resolved->lanes->num_segments(), 0);
  EXPECT_NE(resolved->keep_alive, nullptr);
  EXPECT_TRUE(resolved->fallback_reason.empty());

  scene_.hd_map_id.clear();
  scene_.hd_map_json = kMapJson;
  resolved = resolver.Resolve(scene_, absl::InfiniteFuture());
  ASSERT_TRUE(resolved.ok()) << resolved.status();
  EXPECT_EQ(resolved->source, scene::MapSource::kHd);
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

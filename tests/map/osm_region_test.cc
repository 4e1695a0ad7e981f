// Tests for map/osm_region: the region a tool loads (hivt-train, hivt-synth-traffic,
// hivt-inspect call LoadOsmRegion / LoadOsmLanesInCity with RegionCacheOptions().region) is the
// one the server's RegionCache serves, segment for segment; its area; and loader errors.
#include "map/osm_region.h"

#include <fstream>
#include <memory>
#include <vector>

#include <absl/time/clock.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/paths.h"
#include "geo/city_frame.h"
#include "geo/utm_frame.h"
#include "map/region_cache.h"

namespace hivt::map {
namespace {

const std::filesystem::path kPittsburgh =
    SourceDir() / "data/osm/3bffdcff-c3a7-38b6-a0f2-64196d130958.derived.osm";

geo::CityFrameParams PittsburghFrame() { return *geo::FindAv2CityFrame("PIT"); }

using ::testing::HasSubstr;

void ExpectSameSegments(const LaneIndex& served, const LaneIndex& loaded) {
  ASSERT_EQ(served.num_segments(), loaded.num_segments());
  ASSERT_GT(served.num_segments(), 0);
  const std::vector<LaneSegment> a = served.AllSegments();
  const std::vector<LaneSegment> b = loaded.AllSegments();
  for (size_t s = 0; s < a.size(); ++s) {
    EXPECT_EQ(a[s].polyline_id, b[s].polyline_id) << "segment " << s;
    EXPECT_EQ(a[s].segment_index, b[s].segment_index) << "segment " << s;
    EXPECT_EQ(a[s].start_city_m.x_m, b[s].start_city_m.x_m) << "segment " << s;
    EXPECT_EQ(a[s].start_city_m.y_m, b[s].start_city_m.y_m) << "segment " << s;
    EXPECT_EQ(a[s].end_city_m.x_m, b[s].end_city_m.x_m) << "segment " << s;
    EXPECT_EQ(a[s].end_city_m.y_m, b[s].end_city_m.y_m) << "segment " << s;
    EXPECT_EQ(a[s].is_intersection, b[s].is_intersection) << "segment " << s;
  }
  const std::vector<Point2> near = {a.front().start_city_m, a.back().end_city_m};
  EXPECT_EQ(served.SegmentsNear(near, 100.0), loaded.SegmentsNear(near, 100.0));
}

TEST(OsmRegionTest, TheToolsLoadTheRegionTheServerServes) {
  RegionCacheOptions options;
  options.regions = {{"PIT", kPittsburgh}};
  absl::StatusOr<std::unique_ptr<RegionCache>> cache = RegionCache::Create(options, nullptr);
  ASSERT_TRUE(cache.ok()) << cache.status();
  absl::StatusOr<std::shared_ptr<const MapRegion>> served =
      (*cache)->Get("PIT", absl::Now() + absl::Seconds(60));
  ASSERT_TRUE(served.ok()) << served.status();

  absl::StatusOr<std::shared_ptr<const MapRegion>> loaded =
      LoadOsmRegion(kPittsburgh, "PIT", PittsburghFrame(), RegionCacheOptions().region);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ((*loaded)->source_sha256, (*served)->source_sha256);
  EXPECT_EQ((*loaded)->report.num_polylines, (*served)->report.num_polylines);
  ExpectSameSegments((*served)->index, (*loaded)->index);

  // The lanes themselves (the traffic generator's road graph) come from the same loader.
  absl::StatusOr<OsmLanes> lanes =
      LoadOsmLanesInCity(kPittsburgh, "pittsburgh", RegionCacheOptions().region.lanes);
  ASSERT_TRUE(lanes.ok()) << lanes.status();
  absl::StatusOr<LaneIndex> index =
      LaneIndex::Build(lanes->polylines, RegionCacheOptions().region.index);
  ASSERT_TRUE(index.ok()) << index.status();
  ExpectSameSegments((*served)->index, *index);
}

TEST(OsmRegionTest, RecordsTheLoadAndItsAreaAndFailsOnAMissingFile) {
  absl::StatusOr<std::shared_ptr<const MapRegion>> region =
      LoadOsmRegion(kPittsburgh, "PIT", PittsburghFrame(), OsmRegionOptions(), /*version=*/3);
  ASSERT_TRUE(region.ok()) << region.status();
  EXPECT_EQ((*region)->name, "PIT");
  EXPECT_EQ((*region)->frame.utm_zone, 17);
  EXPECT_EQ((*region)->source_path, kPittsburgh);
  EXPECT_EQ((*region)->version, 3);
  EXPECT_GT((*region)->resident_bytes, 0);
  // The file states its bounds: the area is that box (osmium fileinfo -g header.boxes).
  const LonLatBox& box = (*region)->area.box;
  EXPECT_DOUBLE_EQ(box.min_lon_deg, -79.9552481);
  EXPECT_DOUBLE_EQ(box.max_lat_deg, 40.4645685);
  EXPECT_EQ((*region)->area.polygon.size(), 4u);
  EXPECT_EQ(LoadOsmRegion("/nonexistent.osm", "PIT", PittsburghFrame(), OsmRegionOptions())
                .status()
                .code(),
            absl::StatusCode::kNotFound);
}

TEST(OsmRegionTest, AFileWithoutBoundsWhoseRoadsLieOnALineStillLoadsWithTheirBoxAsItsArea) {
  const std::filesystem::path file =
      std::filesystem::path(::testing::TempDir()) / "hivt_osm_region_one_way.osm";
  std::ofstream(file) << R"(<?xml version="1.0" encoding="UTF-8"?>
<osm version="0.6">
  <node id="1" lat="40.4600" lon="-79.9500"/>
  <node id="2" lat="40.4610" lon="-79.9490"/>
  <way id="10"><nd ref="1"/><nd ref="2"/><tag k="highway" v="residential"/></way>
</osm>
)";
  absl::StatusOr<std::shared_ptr<const MapRegion>> region =
      LoadOsmRegion(file, "PIT", PittsburghFrame(), OsmRegionOptions());
  ASSERT_TRUE(region.ok()) << region.status();
  EXPECT_GT((*region)->num_segments(), 50);
  const LonLatBox& box = (*region)->area.box;
  EXPECT_EQ(box.min_lon_deg, -79.95);
  EXPECT_EQ(box.max_lat_deg, 40.461);
  EXPECT_TRUE((*region)->area.Contains({-79.9495, 40.4605}));
}

TEST(OsmRegionTest, ARegionFarFromItsZonesCentralMeridianIsRefused) {
  // Pittsburgh (80 W) in zone 14 (99 W central meridian): about 1600 km off, scale error ~3 %.
  absl::StatusOr<geo::CityFrameParams> far = geo::UtmFrameAt({-79.95, 40.46}, 14, "far");
  ASSERT_TRUE(far.ok()) << far.status();
  absl::StatusOr<std::shared_ptr<const MapRegion>> region =
      LoadOsmRegion(kPittsburgh, "far", *far, OsmRegionOptions());
  EXPECT_EQ(region.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(region.status().message()), HasSubstr("central meridian of UTM zone 14"));
}

}  // namespace
}  // namespace hivt::map

// Parity of the Lanelet2 map source with the HD one: every bundled AV2 scene's log map, converted
// to Lanelet2 (hivt-map lanelet2 --from-av2) and read back in its city frame, gives the lane
// segments the HD path builds from the JSON, segment for segment.
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/paths.h"
#include "geo/city_frame.h"
#include "map/hd_map_loader.h"
#include "map/lanelet2_from_av2.h"
#include "map/lanelet2_map.h"
#include "scene/scene_dir.h"

namespace hivt::map {
namespace {

struct BundledMap {
  std::string scene;
  std::string city;
};

const std::vector<BundledMap>& BundledMaps() {
  static const auto* const kMaps = new std::vector<BundledMap>{
      {"0a1e6f0a-1817-4a98-b02e-db8c9327d151", "ATX"},
      {"3b3570b4-7b0b-3268-a571-b0889dbf40b6_s000", "MIA"},
      {"3bffdcff-c3a7-38b6-a0f2-64196d130958_s000", "PIT"},
      {"7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s000", "PIT"},
  };
  return *kMaps;
}

// A bundled scene's HD map and its Lanelet2 conversion (hivt-map lanelet2 --from-av2).
struct Converted {
  HdMap hd;
  geo::CityFrameParams frame;
  std::string osm_xml;
};

void Convert(const BundledMap& bundled, Converted* out) {
  absl::StatusOr<scene::SceneDir> dir =
      scene::ReadSceneDir(SourceDir() / "data/scenes" / bundled.scene);
  ASSERT_TRUE(dir.ok()) << dir.status();
  ASSERT_TRUE(dir->hd_map_file.has_value());
  absl::StatusOr<HdMap> hd = LoadHdMapFile(*dir->hd_map_file);
  ASSERT_TRUE(hd.ok()) << hd.status();
  out->frame = *geo::FindAv2CityFrame(bundled.city);
  absl::StatusOr<map_tool::Lanelet2Conversion> converted =
      map_tool::ConvertAv2ToLanelet2(*hd, out->frame);
  ASSERT_TRUE(converted.ok()) << converted.status();
  out->hd = *std::move(hd);
  out->osm_xml = std::move(converted->osm_xml);
}

TEST(Lanelet2ParityTest, EveryBundledHdMapGivesTheSameLaneSegmentsThroughLanelet2) {
  for (const BundledMap& bundled : BundledMaps()) {
    SCOPED_TRACE(bundled.scene);
    Converted converted;
    ASSERT_NO_FATAL_FAILURE(Convert(bundled, &converted));
    absl::StatusOr<Lanelet2Map> lanelet2 = ParseLanelet2Map(converted.osm_xml, converted.frame);
    ASSERT_TRUE(lanelet2.ok()) << lanelet2.status();
    EXPECT_EQ(lanelet2->report.nodes_from_lat_lon, 0) << "the city frame's own coordinates";
    EXPECT_EQ(lanelet2->report.num_cut, 0) << "no AV2 lane is longer than a piece";

    const std::vector<LaneSegment> want = converted.hd.index.AllSegments();
    const std::vector<LaneSegment> got = lanelet2->lanes.index.AllSegments();
    ASSERT_EQ(got.size(), want.size());
    ASSERT_GT(want.size(), 100u);
    double worst_m = 0.0;
    int intersection_segments = 0;
    for (size_t s = 0; s < want.size(); ++s) {
      ASSERT_EQ(got[s].polyline_id, want[s].polyline_id) << s;
      ASSERT_EQ(got[s].segment_index, want[s].segment_index) << s;
      EXPECT_EQ(got[s].is_intersection, want[s].is_intersection) << got[s].polyline_id;
      intersection_segments += want[s].is_intersection ? 1 : 0;
      for (const auto& [a, b] : {std::pair{got[s].start_city_m, want[s].start_city_m},
                                 std::pair{got[s].end_city_m, want[s].end_city_m}}) {
        worst_m = std::max(worst_m, std::hypot(a.x_m - b.x_m, a.y_m - b.y_m));
      }
    }
    EXPECT_LE(worst_m, 1e-6);
    EXPECT_GT(intersection_segments, 0);
  }
}

// Read through lat / lon instead (another frame than the one the local coordinates are in), the
// same map lies within libosmium's 1e-7 degrees of the HD lanes.
TEST(Lanelet2ParityTest, ThroughLatLonTheLanesAgreeToTheCentimetre) {
  Converted converted;
  ASSERT_NO_FATAL_FAILURE(Convert(BundledMaps()[2], &converted));
  geo::CityFrameParams shifted = converted.frame;
  shifted.origin_easting_m += 1e-9;  // not the declared frame: every node is projected
  absl::StatusOr<Lanelet2Map> lanelet2 = ParseLanelet2Map(converted.osm_xml, shifted);
  ASSERT_TRUE(lanelet2.ok()) << lanelet2.status();
  EXPECT_EQ(lanelet2->report.nodes_from_local_xy, 0);
  const std::vector<LaneSegment> want = converted.hd.index.AllSegments();
  const std::vector<LaneSegment> got = lanelet2->lanes.index.AllSegments();
  ASSERT_EQ(got.size(), want.size());
  double worst_m = 0.0;
  for (size_t s = 0; s < want.size(); ++s) {
    worst_m = std::max(worst_m, std::hypot(got[s].start_city_m.x_m - want[s].start_city_m.x_m,
                                           got[s].start_city_m.y_m - want[s].start_city_m.y_m));
  }
  EXPECT_LT(worst_m, 0.02);
}

}  // namespace
}  // namespace hivt::map

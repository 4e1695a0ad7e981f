// Tests for map/osm_loader: which ways are roads, direction tags, markers, object order, missing
// nodes, the four encodings, and bad input (missing, truncated, non-OSM files).
#include "map/osm_loader.h"

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <absl/strings/str_cat.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/paths.h"
#include "common/sha256.h"
#include "geo/city_frame.h"
#include "map/osm_test_support.h"
#include "support/fixture_paths.h"

namespace hivt::map {
namespace {

using ::hivt::testing::FixturePath;
using testing::AsciiOsmMap;
using testing::AsciiWay;
using ::testing::ElementsAre;
using testing::FreshTempDir;
using ::testing::HasSubstr;
using testing::Tags;

testing::AsciiWriteOptions WaysFirst() {
  testing::AsciiWriteOptions options;
  options.ways_first = true;
  return options;
}

testing::AsciiWriteOptions Omitting(std::string nodes) {
  testing::AsciiWriteOptions options;
  options.omit_nodes = std::move(nodes);
  return options;
}

std::filesystem::path TinyFile(std::string_view name) {
  return SourceDir() / "tests/data/osm" / name;
}

std::unique_ptr<geo::CityFrame> Pittsburgh() {
  absl::StatusOr<std::unique_ptr<geo::CityFrame>> frame = geo::CityFrame::Create("PIT");
  EXPECT_TRUE(frame.ok()) << frame.status();
  return *std::move(frame);
}

std::vector<int64_t> WayIds(const OsmRoadNetwork& network) {
  std::vector<int64_t> ids;
  for (const OsmRoadWay& way : network.ways) ids.push_back(way.id);
  return ids;
}

const OsmRoadWay* FindWay(const OsmRoadNetwork& network, int64_t id) {
  for (const OsmRoadWay& way : network.ways) {
    if (way.id == id) return &way;
  }
  return nullptr;
}

// Reads `map` written to a temp file; fails the test on a read error.
OsmRoadNetwork ReadAscii(const AsciiOsmMap& map, const testing::AsciiWriteOptions& options = {}) {
  const std::filesystem::path file = FreshTempDir() / "map.osm";
  map.WriteXml(file, *Pittsburgh(), options);
  absl::StatusOr<OsmRoadNetwork> network = ReadOsmRoadNetwork(file);
  EXPECT_TRUE(network.ok()) << network.status();
  return network.ok() ? *std::move(network) : OsmRoadNetwork{};
}

// More than the 1 MiB chunks XML is streamed in, several times over.
constexpr size_t kManyChunksOfBytes = 5 << 20;

// tests/data/osm/tiny.osm with untagged nodes 1001, 1002, ... before its first way until it has at
// least `min_bytes`.
std::string TinyXmlWithFillerNodes(size_t min_bytes) {
  std::string xml = testing::ReadFile(TinyFile("tiny.osm"));
  std::string filler;
  for (int id = 1001; xml.size() + filler.size() < min_bytes; ++id) {
    filler += " <node id=\"" + std::to_string(id) +
              "\" version=\"1\" lat=\"40.4400000\" lon=\"-80.0100000\"/>\n";
  }
  xml.insert(xml.find(" <way "), filler);
  return xml;
}

// One way per tag set, all over the same two nodes:  A---B
AsciiOsmMap TwoNodes() { return AsciiOsmMap("A---B", 10.0); }

TEST(OsmLoaderTest, KeepsDrivableHighwaysAndDropsEverythingElse) {
  AsciiOsmMap map = TwoNodes();
  int64_t id = 1;
  for (const char* highway :
       {"motorway", "trunk", "primary", "secondary", "tertiary", "unclassified", "residential",
        "motorway_link", "trunk_link", "primary_link", "secondary_link", "tertiary_link",
        "living_street", "service", "busway", "road"}) {
    map.AddWay(AsciiWay{id++, "AB", {{"highway", highway}}});
  }
  const int64_t first_dropped = id;
  for (const char* highway : {"footway", "cycleway", "path", "steps", "pedestrian", "track",
                              "construction", "proposed", "Residential", "bus_stop"}) {
    map.AddWay(AsciiWay{id++, "AB", {{"highway", highway}}});
  }
  map.AddWay(AsciiWay{id++, "AB", {{"building", "yes"}}});
  map.AddWay(AsciiWay{id++, "AB", {{"highway", "residential"}, {"area", "yes"}}});
  for (const char* service : {"parking_aisle", "driveway", "drive-through", "emergency_access"}) {
    map.AddWay(AsciiWay{id++, "AB", {{"highway", "service"}, {"service", service}}});
  }
  const int64_t alley = id;
  map.AddWay(AsciiWay{id++, "AB", {{"highway", "service"}, {"service", "alley"}}});
  const int64_t private_road = id;
  map.AddWay(AsciiWay{id++, "AB", {{"highway", "residential"}, {"access", "private"}}});
  const int64_t not_area = id;
  map.AddWay(AsciiWay{id++, "AB", {{"highway", "primary"}, {"area", "no"}}});

  const OsmRoadNetwork network = ReadAscii(map);
  std::vector<int64_t> expected;
  for (int64_t road = 1; road < first_dropped; ++road) expected.push_back(road);
  expected.push_back(alley);
  expected.push_back(private_road);
  expected.push_back(not_area);
  EXPECT_EQ(WayIds(network), expected);
  EXPECT_EQ(network.report.num_ways, id - 1);
  EXPECT_EQ(network.report.num_road_ways, static_cast<int64_t>(expected.size()));
}

TEST(OsmLoaderTest, ReadsDirectionFromOnewayJunctionAndMotorwayTags) {
  AsciiOsmMap map = TwoNodes();
  struct Case {
    Tags tags;
    OsmDirection expected;
  };
  const std::vector<Case> cases = {
      {{{"highway", "residential"}}, OsmDirection::kTwoWay},
      {{{"highway", "residential"}, {"oneway", "yes"}}, OsmDirection::kForward},
      {{{"highway", "residential"}, {"oneway", "true"}}, OsmDirection::kForward},
      {{{"highway", "residential"}, {"oneway", "1"}}, OsmDirection::kForward},
      {{{"highway", "residential"}, {"oneway", "-1"}}, OsmDirection::kReverse},
      {{{"highway", "residential"}, {"oneway", "reverse"}}, OsmDirection::kReverse},
      {{{"highway", "residential"}, {"oneway", "no"}}, OsmDirection::kTwoWay},
      {{{"highway", "residential"}, {"oneway", "reversible"}}, OsmDirection::kTwoWay},
      {{{"highway", "residential"}, {"oneway", "alternating"}}, OsmDirection::kTwoWay},
      {{{"highway", "residential"}, {"oneway", "YES"}}, OsmDirection::kTwoWay},  // exact match
      {{{"highway", "primary"}, {"junction", "roundabout"}}, OsmDirection::kForward},
      {{{"highway", "primary"}, {"junction", "circular"}}, OsmDirection::kForward},
      {{{"highway", "motorway"}}, OsmDirection::kForward},
      {{{"highway", "motorway"}, {"oneway", "no"}}, OsmDirection::kTwoWay},
      {{{"highway", "motorway_link"}}, OsmDirection::kTwoWay},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    map.AddWay(AsciiWay{static_cast<int64_t>(i + 1), "AB", cases[i].tags});
  }
  const OsmRoadNetwork network = ReadAscii(map);
  ASSERT_EQ(network.ways.size(), cases.size());
  for (size_t i = 0; i < cases.size(); ++i) {
    std::string tags;
    for (const auto& [k, v] : cases[i].tags) absl::StrAppend(&tags, k, "=", v, " ");
    EXPECT_EQ(network.ways[i].direction, cases[i].expected) << "case " << i << ": " << tags;
  }
}

TEST(OsmLoaderTest, FindsStopSignsAndTrafficLightsOnAndOffRoads) {
  //   A---B---C---D---E---F---G
  //                H   (H is on no way)
  AsciiOsmMap map(R"(
A---B---C---D---E---F---G
                H
)",
                  5.0);
  map.AddWay(AsciiWay{1, "ABCDEFG", {{"highway", "residential"}}});
  map.TagNode('A', {{"highway", "traffic_signals"}});
  map.TagNode('B', {{"highway", "stop"}});
  map.TagNode('C', {{"highway", "crossing"}, {"crossing", "traffic_signals"}});
  map.TagNode('D', {{"highway", "crossing"}, {"crossing", "marked"}});
  map.TagNode('E', {{"highway", "give_way"}});
  map.TagNode('F', {{"railway", "level_crossing"}});
  map.TagNode('G', {{"crossing", "traffic_signals"}});  // without highway=crossing: still a light
  map.TagNode('H', {{"highway", "traffic_signals"}});
  const OsmRoadNetwork network = ReadAscii(map);
  std::vector<int64_t> ids;
  for (const OsmMarkerNode& marker : network.markers) ids.push_back(marker.id);
  EXPECT_THAT(
      ids, ElementsAre(AsciiOsmMap::NodeId('A'), AsciiOsmMap::NodeId('B'), AsciiOsmMap::NodeId('C'),
                       AsciiOsmMap::NodeId('G'), AsciiOsmMap::NodeId('H')));
  EXPECT_EQ(network.report.num_markers, 5);
}

TEST(OsmLoaderTest, ResolvesWaysWrittenBeforeTheirNodes) {
  //   A---B---C
  AsciiOsmMap map("A---B---C", 10.0);
  map.AddWay(AsciiWay{7, "ABC", {{"highway", "primary"}}});
  const OsmRoadNetwork nodes_first = ReadAscii(map);
  const OsmRoadNetwork ways_first = ReadAscii(map, WaysFirst());
  ASSERT_EQ(ways_first.way_nodes.size(), 3u);
  EXPECT_EQ(ways_first.report.num_missing_node_refs, 0);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_TRUE(ways_first.way_nodes[i].present()) << i;
    EXPECT_EQ(ways_first.way_nodes[i].lon_deg, nodes_first.way_nodes[i].lon_deg) << i;
    EXPECT_EQ(ways_first.way_nodes[i].lat_deg, nodes_first.way_nodes[i].lat_deg) << i;
  }
}

TEST(OsmLoaderTest, MarksAndCountsReferencesToNodesNotInTheFile) {
  //   A---B---C---D---E      (B and D are cut off by the extract)
  AsciiOsmMap map("A---B---C---D---E", 10.0);
  map.AddWay(AsciiWay{1, "ABCDE", {{"highway", "residential"}}});
  map.AddWay(AsciiWay{2, "CD", {{"highway", "footway"}}});  // not a road: its refs don't count
  const OsmRoadNetwork network = ReadAscii(map, Omitting("BD"));
  ASSERT_EQ(network.ways.size(), 1u);
  ASSERT_EQ(network.ways[0].num_nodes, 5u);
  std::vector<bool> present;
  for (const OsmWayNode& node : network.way_nodes) present.push_back(node.present());
  EXPECT_THAT(present, ElementsAre(true, false, true, false, true));
  EXPECT_EQ(network.report.num_missing_node_refs, 2);
  EXPECT_EQ(network.report.num_kept_nodes, 3);
  EXPECT_EQ(network.report.num_nodes, 3);
}

TEST(OsmLoaderTest, CountsSharedNodesOnceAsKeptNodes) {
  //   A---B---C
  //       |
  //       D
  AsciiOsmMap map(R"(
A---B---C
    |
    D
)",
                  10.0);
  map.AddWay(AsciiWay{1, "ABC", {{"highway", "residential"}}});
  map.AddWay(AsciiWay{2, "BD", {{"highway", "residential"}}});
  const OsmRoadNetwork network = ReadAscii(map);
  EXPECT_EQ(network.way_nodes.size(), 5u);
  EXPECT_EQ(network.report.num_kept_nodes, 4);
}

TEST(OsmLoaderTest, SortsWaysByIdAndKeepsTheFirstOfARepeatedId) {
  AsciiOsmMap map("A---B---C", 10.0);
  map.AddWay(AsciiWay{30, "AB", {{"highway", "residential"}}});
  map.AddWay(AsciiWay{10, "BC", {{"highway", "residential"}}});
  map.AddWay(AsciiWay{20, "ABC", {{"highway", "residential"}}});
  map.AddWay(AsciiWay{10, "ABC", {{"highway", "residential"}}});
  const OsmRoadNetwork network = ReadAscii(map);
  EXPECT_THAT(WayIds(network), ElementsAre(10, 20, 30));
  EXPECT_EQ(FindWay(network, 10)->num_nodes, 2u);
}

TEST(OsmLoaderTest, ReadsTheSameNetworkFromXmlBz2GzipAndPbf) {
  absl::StatusOr<OsmRoadNetwork> xml = ReadOsmRoadNetwork(TinyFile("tiny.osm"));
  ASSERT_TRUE(xml.ok()) << xml.status();
  // tests/data/osm/tiny.osm: ways 10, 11 and 13 are roads; 12 is a footway; node 6 is missing.
  EXPECT_THAT(WayIds(*xml), ElementsAre(10, 11, 13));
  EXPECT_EQ(xml->report.num_nodes, 6);
  EXPECT_EQ(xml->report.num_ways, 4);
  EXPECT_EQ(xml->report.num_missing_node_refs, 1);
  EXPECT_EQ(xml->report.num_markers, 2);
  EXPECT_EQ(FindWay(*xml, 13)->direction, OsmDirection::kReverse);
  for (const char* name : {"tiny.osm.bz2", "tiny.osm.gz", "tiny.osm.pbf"}) {
    absl::StatusOr<OsmRoadNetwork> other = ReadOsmRoadNetwork(TinyFile(name));
    ASSERT_TRUE(other.ok()) << name << ": " << other.status();
    EXPECT_EQ(WayIds(*other), WayIds(*xml)) << name;
    ASSERT_EQ(other->way_nodes.size(), xml->way_nodes.size()) << name;
    for (size_t i = 0; i < xml->way_nodes.size(); ++i) {
      EXPECT_EQ(other->way_nodes[i].present(), xml->way_nodes[i].present()) << name << " " << i;
      if (!xml->way_nodes[i].present()) continue;
      EXPECT_EQ(other->way_nodes[i].lon_deg, xml->way_nodes[i].lon_deg) << name << " " << i;
      EXPECT_EQ(other->way_nodes[i].lat_deg, xml->way_nodes[i].lat_deg) << name << " " << i;
    }
    EXPECT_EQ(other->report.num_markers, xml->report.num_markers) << name;
    EXPECT_EQ(other->report.num_missing_node_refs, 1) << name;
  }
}

TEST(OsmLoaderTest, ParsesBytesInEveryFormatAndNamesTheirDigest) {
  for (const char* name : {"tiny.osm", "tiny.osm.bz2", "tiny.osm.gz", "tiny.osm.pbf"}) {
    std::ifstream in(TinyFile(name), std::ios::binary);
    const std::string bytes(std::istreambuf_iterator<char>(in), {});
    absl::StatusOr<OsmRoadNetwork> from_file = ReadOsmRoadNetwork(TinyFile(name));
    ASSERT_TRUE(from_file.ok()) << name << ": " << from_file.status();
    EXPECT_EQ(from_file->report.source_sha256, Sha256Hex(bytes)) << name;
    // The suffix of the name picks the format, as for a path.
    absl::StatusOr<OsmRoadNetwork> from_bytes =
        ParseOsmRoadNetwork(bytes, std::string("m/") + name);
    ASSERT_TRUE(from_bytes.ok()) << name << ": " << from_bytes.status();
    EXPECT_EQ(WayIds(*from_bytes), WayIds(*from_file)) << name;
    EXPECT_EQ(from_bytes->way_nodes.size(), from_file->way_nodes.size()) << name;
    EXPECT_EQ(from_bytes->report.source_sha256, from_file->report.source_sha256) << name;
  }
  EXPECT_EQ(ParseOsmRoadNetwork("", "empty.osm").status().code(),
            absl::StatusCode::kInvalidArgument);
  absl::StatusOr<OsmRoadNetwork> unnamed = ParseOsmRoadNetwork("<osm/>", "no_suffix");
  EXPECT_EQ(unnamed.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(unnamed.status().message()), HasSubstr("unknown OSM format"));
}

TEST(OsmLoaderTest, StreamsXmlOfManyChunksToTheSameNetworkAndDigestAsItsBytes) {
  const std::string xml = TinyXmlWithFillerNodes(kManyChunksOfBytes);
  const std::filesystem::path file = FreshTempDir() / "large.osm";
  testing::WriteFile(file, xml);
  absl::StatusOr<OsmRoadNetwork> streamed = ReadOsmRoadNetwork(file);
  ASSERT_TRUE(streamed.ok()) << streamed.status();
  absl::StatusOr<OsmRoadNetwork> tiny = ReadOsmRoadNetwork(TinyFile("tiny.osm"));
  ASSERT_TRUE(tiny.ok()) << tiny.status();
  EXPECT_EQ(streamed->report.source_sha256, Sha256Hex(xml));
  EXPECT_GT(streamed->report.num_nodes, 50000);
  EXPECT_EQ(WayIds(*streamed), WayIds(*tiny));
  ASSERT_EQ(streamed->way_nodes.size(), tiny->way_nodes.size());
  for (size_t i = 0; i < tiny->way_nodes.size(); ++i) {
    EXPECT_EQ(streamed->way_nodes[i].present(), tiny->way_nodes[i].present()) << i;
    if (!tiny->way_nodes[i].present()) continue;
    EXPECT_EQ(streamed->way_nodes[i].lon_deg, tiny->way_nodes[i].lon_deg) << i;
    EXPECT_EQ(streamed->way_nodes[i].lat_deg, tiny->way_nodes[i].lat_deg) << i;
  }
  EXPECT_EQ(streamed->report.num_markers, tiny->report.num_markers);
  absl::StatusOr<OsmRoadNetwork> from_bytes = ParseOsmRoadNetwork(xml, file.string());
  ASSERT_TRUE(from_bytes.ok()) << from_bytes.status();
  EXPECT_EQ(from_bytes->report.source_sha256, streamed->report.source_sha256);
  EXPECT_EQ(from_bytes->report.num_nodes, streamed->report.num_nodes);
}

TEST(OsmLoaderTest, ReadsRealOverpassOutputWithWaysBeforeNodesLikeItsPbf) {
  const std::filesystem::path overpass =
      FixturePath("data/osm/real/miami_downtown_2024-08.overpass.osm");
  const std::filesystem::path pbf = FixturePath("data/osm/real/miami_downtown_2024-08.osm.pbf");
  if (!std::filesystem::exists(overpass) || !std::filesystem::exists(pbf)) {
    GTEST_SKIP() << "shared data absent: " << overpass << " / " << pbf;
  }
  absl::StatusOr<OsmRoadNetwork> from_xml = ReadOsmRoadNetwork(overpass);
  ASSERT_TRUE(from_xml.ok()) << from_xml.status();
  absl::StatusOr<OsmRoadNetwork> from_pbf = ReadOsmRoadNetwork(pbf);
  ASSERT_TRUE(from_pbf.ok()) << from_pbf.status();
  // data/osm/README.md: 11 479 nodes, 1 735 ways, all nodes of the ways included.
  EXPECT_EQ(from_xml->report.num_nodes, 11479);
  EXPECT_EQ(from_xml->report.num_ways, 1735);
  EXPECT_EQ(from_xml->report.num_missing_node_refs, 0);
  EXPECT_EQ(from_xml->report.num_road_ways, 930);  // the 805 ways without highway are not
  EXPECT_EQ(WayIds(*from_xml), WayIds(*from_pbf));
  ASSERT_EQ(from_xml->way_nodes.size(), from_pbf->way_nodes.size());
  for (size_t i = 0; i < from_xml->way_nodes.size(); ++i) {
    ASSERT_EQ(from_xml->way_nodes[i].lon_deg, from_pbf->way_nodes[i].lon_deg) << i;
    ASSERT_EQ(from_xml->way_nodes[i].lat_deg, from_pbf->way_nodes[i].lat_deg) << i;
  }
}

// Bad input: every case must come back as a Status naming the file, never a crash or an empty map.
class OsmLoaderBadInputTest : public ::testing::Test {
 protected:
  void ExpectError(const std::filesystem::path& file, absl::StatusCode code,
                   std::string_view reason) {
    absl::StatusOr<OsmRoadNetwork> network = ReadOsmRoadNetwork(file);
    ASSERT_FALSE(network.ok()) << file << " read as a map with " << network->ways.size()
                               << " road ways";
    EXPECT_EQ(network.status().code(), code) << network.status();
    EXPECT_THAT(std::string(network.status().message()), HasSubstr(file.string()));
    EXPECT_THAT(std::string(network.status().message()), HasSubstr(std::string(reason)));
  }

  std::filesystem::path dir_ = FreshTempDir();
};

TEST_F(OsmLoaderBadInputTest, MissingFileIsNotFound) {
  ExpectError(dir_ / "nowhere.osm", absl::StatusCode::kNotFound, "does not exist");
}

TEST_F(OsmLoaderBadInputTest, DirectoryIsNotFound) {
  std::filesystem::create_directories(dir_ / "maps.osm");
  ExpectError(dir_ / "maps.osm", absl::StatusCode::kNotFound, "not a regular file");
}

TEST_F(OsmLoaderBadInputTest, EmptyFileIsInvalid) {
  testing::WriteFile(dir_ / "empty.osm", "");
  ExpectError(dir_ / "empty.osm", absl::StatusCode::kInvalidArgument, "empty file");
}

TEST_F(OsmLoaderBadInputTest, TruncatedXmlIsInvalid) {
  const std::string xml = testing::ReadFile(TinyFile("tiny.osm"));
  for (size_t length : {xml.size() / 3, xml.size() / 2, xml.size() - 8}) {
    const std::filesystem::path file = dir_ / ("cut_" + std::to_string(length) + ".osm");
    testing::WriteFile(file, std::string_view(xml).substr(0, length));
    ExpectError(file, absl::StatusCode::kInvalidArgument, "cannot read as OSM data");
  }
}

TEST_F(OsmLoaderBadInputTest, TruncatedPbfIsInvalid) {
  const std::string pbf = testing::ReadFile(TinyFile("tiny.osm.pbf"));
  for (size_t length : {size_t{3}, pbf.size() / 2, pbf.size() - 1}) {
    const std::filesystem::path file = dir_ / ("cut_" + std::to_string(length) + ".osm.pbf");
    testing::WriteFile(file, std::string_view(pbf).substr(0, length));
    ExpectError(file, absl::StatusCode::kInvalidArgument, "cannot read as OSM data");
  }
}

// Found by fuzz/osm_pbf_fuzzer: a BlobHeader without its type field, which libosmium would
// compare through strncmp with a null pointer and then accept.
TEST_F(OsmLoaderBadInputTest, PbfBlobWithoutATypeIsInvalid) {
  const std::filesystem::path file =
      SourceDir() / "fuzz/corpus/osm_pbf_fuzzer/blob_header_without_type.osm.pbf";
  ExpectError(file, absl::StatusCode::kInvalidArgument, "PBF blob 0 has no type");
}

// Found by fuzz/osm_pbf_fuzzer: libosmium kept the descriptor of every PBF file it failed to
// parse, so a server retrying a broken region ran out of them. Streamed XML that breaks in its
// first chunk, with megabytes still to read, must end its reading and close the file too.
TEST_F(OsmLoaderBadInputTest, FailedReadsLeaveNoDescriptorOpen) {
  const std::string pbf = testing::ReadFile(TinyFile("tiny.osm.pbf"));
  testing::WriteFile(dir_ / "cut.osm.pbf", std::string_view(pbf).substr(0, pbf.size() / 2));
  testing::WriteFile(dir_ / "broken_early.osm", "<osm><node id=\"1\" lat=\"1\"></way>" +
                                                    std::string(kManyChunksOfBytes, '\n'));
  auto open_descriptors = [] {
    return std::distance(std::filesystem::directory_iterator("/proc/self/fd"),
                         std::filesystem::directory_iterator());
  };
  const auto before = open_descriptors();
  for (const char* name : {"cut.osm.pbf", "broken_early.osm"}) {
    for (int i = 0; i < 20; ++i) ASSERT_FALSE(ReadOsmRoadNetwork(dir_ / name).ok()) << name;
  }
  EXPECT_EQ(open_descriptors(), before);
}

TEST_F(OsmLoaderBadInputTest, XmlTruncatedAfterManyChunksIsInvalid) {
  const std::string xml = TinyXmlWithFillerNodes(kManyChunksOfBytes);
  testing::WriteFile(dir_ / "cut_late.osm", std::string_view(xml).substr(0, xml.size() - 100));
  ExpectError(dir_ / "cut_late.osm", absl::StatusCode::kInvalidArgument, "cannot read as OSM data");
}

TEST_F(OsmLoaderBadInputTest, TruncatedBzip2IsInvalid) {
  const std::string bz2 = testing::ReadFile(TinyFile("tiny.osm.bz2"));
  testing::WriteFile(dir_ / "cut.osm.bz2", std::string_view(bz2).substr(0, bz2.size() / 2));
  ExpectError(dir_ / "cut.osm.bz2", absl::StatusCode::kInvalidArgument, "cannot read as OSM data");
}

TEST_F(OsmLoaderBadInputTest, XmlThatIsNotOsmIsInvalid) {
  testing::WriteFile(dir_ / "page.osm", "<?xml version=\"1.0\"?>\n<html><body>404</body></html>\n");
  ExpectError(dir_ / "page.osm", absl::StatusCode::kInvalidArgument, "cannot read as OSM data");
}

TEST_F(OsmLoaderBadInputTest, PlainTextIsInvalid) {
  testing::WriteFile(dir_ / "notes.osm", "way_id,segment\n1,2\n");
  ExpectError(dir_ / "notes.osm", absl::StatusCode::kInvalidArgument, "cannot read as OSM data");
}

TEST_F(OsmLoaderBadInputTest, XmlNamedPbfIsInvalid) {
  testing::WriteFile(dir_ / "map.osm.pbf", testing::ReadFile(TinyFile("tiny.osm")));
  ExpectError(dir_ / "map.osm.pbf", absl::StatusCode::kInvalidArgument, "cannot read as OSM data");
}

TEST_F(OsmLoaderBadInputTest, BinaryGarbageIsInvalid) {
  std::string garbage;
  for (int i = 0; i < 4096; ++i) garbage.push_back(static_cast<char>((i * 7919) % 251));
  testing::WriteFile(dir_ / "noise.osm", garbage);
  testing::WriteFile(dir_ / "noise.osm.pbf", garbage);
  testing::WriteFile(dir_ / "noise.osm.gz", garbage);
  ExpectError(dir_ / "noise.osm", absl::StatusCode::kInvalidArgument, "cannot read as OSM data");
  ExpectError(dir_ / "noise.osm.pbf", absl::StatusCode::kInvalidArgument,
              "cannot read as OSM data");
  ExpectError(dir_ / "noise.osm.gz", absl::StatusCode::kInvalidArgument, "cannot read as OSM data");
}

TEST_F(OsmLoaderBadInputTest, UnknownSuffixIsInvalid) {
  testing::WriteFile(dir_ / "map.txt", testing::ReadFile(TinyFile("tiny.osm")));
  ExpectError(dir_ / "map.txt", absl::StatusCode::kInvalidArgument, "unknown OSM format");
  // A suffix libosmium knows but cannot read (it writes GeoJSON, never reads it).
  testing::WriteFile(dir_ / "map.json", testing::ReadFile(TinyFile("tiny.osm")));
  ExpectError(dir_ / "map.json", absl::StatusCode::kInvalidArgument, "cannot read as OSM data");
}

}  // namespace
}  // namespace hivt::map

// Test support for the OSM tests: ASCII maps to OSM XML, temp files.
#include "map/osm_test_support.h"

#include <cctype>
#include <fstream>
#include <iomanip>
#include <sstream>

#include <gtest/gtest.h>

#include "common/xml_escape.h"

namespace hivt::map::testing {
namespace {

void WriteTags(std::ostream& out, const Tags& tags) {
  for (const auto& [key, value] : tags) {
    out << "  <tag k=\"" << XmlEscape(key) << "\" v=\"" << XmlEscape(value) << "\"/>\n";
  }
}

}  // namespace

AsciiOsmMap::AsciiOsmMap(std::string_view drawing, double grid_m, geo::CityPoint origin) {
  int row = 0;
  int col = 0;
  bool leading_newline = true;  // a raw string usually opens with one; it is not row 0
  for (char c : drawing) {
    if (c == '\n') {
      if (!leading_newline) ++row;
      leading_newline = false;
      col = 0;
      continue;
    }
    leading_newline = false;
    if (std::isalnum(static_cast<unsigned char>(c))) {
      EXPECT_EQ(positions_.count(c), 0u) << "node " << c << " drawn twice";
      positions_[c] = geo::CityPoint{origin.x_m + col * grid_m, origin.y_m - row * grid_m};
    }
    ++col;
  }
}

geo::CityPoint AsciiOsmMap::Position(char node) const {
  auto it = positions_.find(node);
  EXPECT_NE(it, positions_.end()) << "node " << node << " is not in the drawing";
  return it == positions_.end() ? geo::CityPoint{} : it->second;
}

void AsciiOsmMap::WriteXml(const std::filesystem::path& file, geo::CityFrame& frame,
                           const AsciiWriteOptions& options) const {
  std::ostringstream nodes;
  nodes << std::fixed << std::setprecision(7);
  for (const auto& [letter, position] : positions_) {
    if (options.omit_nodes.find(letter) != std::string::npos) continue;
    absl::StatusOr<geo::LonLat> wgs84 = frame.ToWgs84(position);
    ASSERT_TRUE(wgs84.ok()) << wgs84.status();
    nodes << " <node id=\"" << NodeId(letter) << "\" lat=\"" << wgs84->lat_deg << "\" lon=\""
          << wgs84->lon_deg << "\"";
    auto tags = node_tags_.find(letter);
    if (tags == node_tags_.end()) {
      nodes << "/>\n";
    } else {
      nodes << ">\n";
      WriteTags(nodes, tags->second);
      nodes << " </node>\n";
    }
  }
  std::ostringstream ways;
  for (const AsciiWay& way : ways_) {
    ways << " <way id=\"" << way.id << "\">\n";
    for (char letter : way.nodes) {
      EXPECT_EQ(positions_.count(letter), 1u) << "way " << way.id << ": no node " << letter;
      ways << "  <nd ref=\"" << NodeId(letter) << "\"/>\n";
    }
    WriteTags(ways, way.tags);
    ways << " </way>\n";
  }
  std::ostringstream xml;
  xml << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<osm version=\"0.6\" generator=\"ascii\">\n";
  xml << (options.ways_first ? ways.str() + nodes.str() : nodes.str() + ways.str());
  xml << "</osm>\n";
  WriteFile(file, xml.str());
}

std::filesystem::path FreshTempDir() {
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::filesystem::path dir = std::filesystem::path(::testing::TempDir()) / "hivt_osm_test" /
                              (std::string(info->test_suite_name()) + "." + info->name());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

void WriteFile(const std::filesystem::path& file, std::string_view bytes) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  EXPECT_TRUE(out.good()) << "cannot write " << file;
}

std::string ReadFile(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  EXPECT_TRUE(in.is_open()) << "cannot read " << file;
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

}  // namespace hivt::map::testing

// Test support for the OSM tests: small maps drawn in ASCII and written as OSM XML, temp files.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "geo/city_frame.h"

namespace hivt::map::testing {

using Tags = std::vector<std::pair<std::string, std::string>>;

struct AsciiWay {
  int64_t id = 0;
  std::string nodes;  // node letters in digitisation order, e.g. "ABCD"
  Tags tags;
};

struct AsciiWriteOptions {
  bool ways_first = false;  // Overpass order: every way before any node
  std::string omit_nodes;   // letters referenced by ways but not written (an extract cut them)
};

// A map drawn on a grid, as in Valhalla's gurka tests:
//
//   A---B---C
//       |
//       D
//
// Every letter or digit is a node; other characters are decoration. Column c, row r is at
// origin + (c * grid_m, -r * grid_m) in the city frame (north up). Node ids are 100 + the
// character's code, so 'A' is node 165.
class AsciiOsmMap {
 public:
  AsciiOsmMap(std::string_view drawing, double grid_m, geo::CityPoint origin = {});

  static int64_t NodeId(char node) { return 100 + static_cast<unsigned char>(node); }
  // The drawn position (before the file's 7-decimal rounding, about 1 cm).
  geo::CityPoint Position(char node) const;

  // A node off the grid, e.g. a second node on top of a drawn one.
  void AddNode(char node, geo::CityPoint position) { positions_[node] = position; }
  void TagNode(char node, Tags tags) { node_tags_[node] = std::move(tags); }
  void AddWay(AsciiWay way) { ways_.push_back(std::move(way)); }

  // Writes OSM XML with WGS84 coordinates in `frame`; fails the current test on a bad letter.
  void WriteXml(const std::filesystem::path& file, geo::CityFrame& frame,
                const AsciiWriteOptions& options = {}) const;

 private:
  std::map<char, geo::CityPoint> positions_;
  std::map<char, Tags> node_tags_;
  std::vector<AsciiWay> ways_;
};

// A fresh, empty directory below the gtest temp dir, named after the running test.
std::filesystem::path FreshTempDir();

void WriteFile(const std::filesystem::path& file, std::string_view bytes);
std::string ReadFile(const std::filesystem::path& file);

}  // namespace hivt::map::testing

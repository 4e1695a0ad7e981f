// Where a region serves: its name rules, its area on Earth (a WGS84 polygon with its box), and a
// locator that finds the region whose area holds a point, for scenes sent in WGS84 or a local
// frame without a region (docs/api.md sections 2 and 3).
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <absl/status/status.h>
#include <absl/status/statusor.h>
#include <absl/strings/string_view.h>
#include <absl/types/span.h>

#include "geo/city_frame.h"

namespace hivt::map {

// Region names: one of the six AV2 codes ("PIT"), or [a-z0-9][a-z0-9._-]{0,62}. A name that
// spells an AV2 code or city name otherwise ("pit", "pittsburgh") is refused, so that one city
// never has two regions that read alike. The message says what is wrong and names `field`.
absl::Status ValidateRegionName(absl::string_view name, absl::string_view field);

struct LonLatBox {
  double min_lon_deg = 0.0;
  double min_lat_deg = 0.0;
  double max_lon_deg = 0.0;
  double max_lat_deg = 0.0;
  bool Contains(const geo::LonLat& point) const {
    return point.lon_deg >= min_lon_deg && point.lon_deg <= max_lon_deg &&
           point.lat_deg >= min_lat_deg && point.lat_deg <= max_lat_deg;
  }
};

// A region's area: an outer ring, counter-clockwise, first point not repeated, at most
// kMaxAreaPoints points, and its bounding box. Regions do not cross the antimeridian.
struct RegionArea {
  std::vector<geo::LonLat> polygon;
  LonLatBox box;
  bool Contains(const geo::LonLat& point) const;  // inside or on the ring
  double SquareDegrees() const;                   // the ring's area, to rank nested regions
};
inline constexpr size_t kMaxAreaPoints = 1024;

// The box of `points`, which must not be empty.
LonLatBox BoxOfPoints(absl::Span<const geo::LonLat> points);

// The area of a box.
RegionArea AreaOfBox(const LonLatBox& box);

// The convex hull of `points`, reduced to at most kMaxAreaPoints vertices by keeping every k-th
// (the hull of those still holds nearly all). Fails on fewer than three distinct points.
absl::StatusOr<RegionArea> ConvexHullArea(absl::Span<const geo::LonLat> points);

// The bounding box an OSM file's header states (PBF HeaderBBox, XML <bounds>), without reading
// its objects; nullopt when it states none. NotFound / InvalidArgument as ReadOsmRoadNetwork.
absl::StatusOr<std::optional<LonLatBox>> ReadOsmFileBounds(const std::filesystem::path& file);

// Finds the region whose area holds a point: the smallest one when several do. A uniform grid of
// one-degree cells lists the regions whose box touches each cell, so a lookup tests the few
// polygons of one cell whatever the number of regions. Immutable once built; thread-safe.
class RegionLocator {
 public:
  struct Entry {
    std::string name;
    RegionArea area;
  };
  RegionLocator() = default;
  explicit RegionLocator(std::vector<Entry> entries);

  // The name of the smallest region holding `point`; nullopt when none does.
  std::optional<std::string> Find(const geo::LonLat& point) const;

 private:
  std::vector<Entry> entries_;                                    // by area, smallest first
  std::vector<std::pair<int64_t, std::vector<uint32_t>>> cells_;  // cell key -> entries, sorted
};

// What the service edge asks of the configured regions to put a scene into its frame
// (map::RegionCache answers; tests use fixed values). Thread-safe.
class RegionDirectory {
 public:
  virtual ~RegionDirectory() = default;
  // The frame of region `name`; nullopt for a name not configured.
  virtual std::optional<geo::CityFrameParams> Frame(const std::string& name) const = 0;
  // The area of region `name`, when known.
  virtual std::optional<RegionArea> Area(const std::string& name) = 0;
  // The smallest region whose known area holds `point`.
  virtual std::optional<std::string> Find(const geo::LonLat& point) = 0;
};

}  // namespace hivt::map

#include "map/region_area.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <utility>

#include <absl/strings/match.h>
#include <absl/strings/str_cat.h>
#include <osmium/io/any_input.hpp>
#include <osmium/io/reader.hpp>

#include "common/region_name.h"

namespace hivt::map {
namespace {

// Twice the signed area of triangle (o, a, b): positive when o -> a -> b turns left.
double Cross(const geo::LonLat& o, const geo::LonLat& a, const geo::LonLat& b) {
  return (a.lon_deg - o.lon_deg) * (b.lat_deg - o.lat_deg) -
         (a.lat_deg - o.lat_deg) * (b.lon_deg - o.lon_deg);
}

absl::Status NoArea(size_t distinct_positions) {
  return absl::InvalidArgumentError(
      absl::StrCat("the road nodes span no area (", distinct_positions, " distinct positions)"));
}

int64_t CellKey(int64_t lon_cell, int64_t lat_cell) { return lat_cell * 1000 + lon_cell; }

}  // namespace

absl::Status ValidateRegionName(absl::string_view name, absl::string_view field) {
  for (const geo::CityFrameParams& city : geo::Av2CityFrames()) {
    if (name == city.code) return absl::OkStatus();
    if (absl::EqualsIgnoreCase(name, city.code) || absl::EqualsIgnoreCase(name, city.city_name)) {
      return absl::InvalidArgumentError(absl::StrCat(field, ": \"", name, "\" spells the AV2 city ",
                                                     city.code, "; name its region \"", city.code,
                                                     "\""));
    }
  }
  if (!IsWellFormedRegionName(std::string_view(name.data(), name.size()))) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": \"", name,
                     "\" is not a region name (an AV2 code such as PIT, or 1-63 characters of "
                     "a-z, 0-9, '.', '_', '-' starting with a letter or digit)"));
  }
  return absl::OkStatus();
}

bool RegionArea::Contains(const geo::LonLat& point) const {
  if (polygon.size() < 3 || !box.Contains(point)) return false;
  // Crossing number, with points on an edge counted as inside.
  bool inside = false;
  for (size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) {
    const geo::LonLat& a = polygon[i];
    const geo::LonLat& b = polygon[j];
    const double cross = Cross(a, b, point);
    const bool within_edge_box = point.lon_deg >= std::min(a.lon_deg, b.lon_deg) &&
                                 point.lon_deg <= std::max(a.lon_deg, b.lon_deg) &&
                                 point.lat_deg >= std::min(a.lat_deg, b.lat_deg) &&
                                 point.lat_deg <= std::max(a.lat_deg, b.lat_deg);
    if (cross == 0.0 && within_edge_box) return true;
    if ((a.lat_deg > point.lat_deg) != (b.lat_deg > point.lat_deg) &&
        point.lon_deg <
            (b.lon_deg - a.lon_deg) * (point.lat_deg - a.lat_deg) / (b.lat_deg - a.lat_deg) +
                a.lon_deg) {
      inside = !inside;
    }
  }
  return inside;
}

double RegionArea::SquareDegrees() const {
  double twice = 0.0;
  for (size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) {
    twice += polygon[j].lon_deg * polygon[i].lat_deg - polygon[i].lon_deg * polygon[j].lat_deg;
  }
  return std::abs(twice) / 2.0;
}

LonLatBox BoxOfPoints(absl::Span<const geo::LonLat> points) {
  LonLatBox box{points[0].lon_deg, points[0].lat_deg, points[0].lon_deg, points[0].lat_deg};
  for (const geo::LonLat& p : points) {
    box.min_lon_deg = std::min(box.min_lon_deg, p.lon_deg);
    box.min_lat_deg = std::min(box.min_lat_deg, p.lat_deg);
    box.max_lon_deg = std::max(box.max_lon_deg, p.lon_deg);
    box.max_lat_deg = std::max(box.max_lat_deg, p.lat_deg);
  }
  return box;
}

RegionArea AreaOfBox(const LonLatBox& box) {
  RegionArea area;
  area.polygon = {{box.min_lon_deg, box.min_lat_deg},
                  {box.max_lon_deg, box.min_lat_deg},
                  {box.max_lon_deg, box.max_lat_deg},
                  {box.min_lon_deg, box.max_lat_deg}};
  area.box = box;
  return area;
}

absl::StatusOr<RegionArea> ConvexHullArea(absl::Span<const geo::LonLat> points) {
  std::vector<geo::LonLat> sorted(points.begin(), points.end());
  std::sort(sorted.begin(), sorted.end(), [](const geo::LonLat& a, const geo::LonLat& b) {
    return a.lon_deg != b.lon_deg ? a.lon_deg < b.lon_deg : a.lat_deg < b.lat_deg;
  });
  sorted.erase(std::unique(sorted.begin(), sorted.end(),
                           [](const geo::LonLat& a, const geo::LonLat& b) {
                             return a.lon_deg == b.lon_deg && a.lat_deg == b.lat_deg;
                           }),
               sorted.end());
  // Fewer than three positions make no hull, and none at all would underflow the upper chain.
  if (sorted.size() < 3) return NoArea(sorted.size());
  // Andrew's monotone chain: lower hull left to right, then upper hull right to left.
  std::vector<geo::LonLat> hull(2 * sorted.size());
  size_t k = 0;
  for (const geo::LonLat& p : sorted) {
    while (k >= 2 && Cross(hull[k - 2], hull[k - 1], p) <= 0.0) --k;
    hull[k++] = p;
  }
  for (size_t i = sorted.size() - 1, lower = k + 1; i-- > 0;) {
    while (k >= lower && Cross(hull[k - 2], hull[k - 1], sorted[i]) <= 0.0) --k;
    hull[k++] = sorted[i];
  }
  hull.resize(k > 0 ? k - 1 : 0);  // the last point repeats the first
  if (hull.size() < 3) return NoArea(sorted.size());
  if (hull.size() > kMaxAreaPoints) {
    const size_t step = (hull.size() + kMaxAreaPoints - 1) / kMaxAreaPoints;
    std::vector<geo::LonLat> kept;
    for (size_t i = 0; i < hull.size(); i += step) kept.push_back(hull[i]);
    hull = std::move(kept);
  }
  RegionArea area;
  area.box = BoxOfPoints(hull);
  area.polygon = std::move(hull);
  return area;
}

absl::StatusOr<std::optional<LonLatBox>> ReadOsmFileBounds(const std::filesystem::path& file) {
  std::error_code error;
  if (!std::filesystem::is_regular_file(file, error)) {
    return absl::NotFoundError(absl::StrCat(file.string(), ": no such file"));
  }
  try {
    osmium::io::Reader reader(file.string(), osmium::osm_entity_bits::nothing);
    const osmium::io::Header header = reader.header();
    reader.close();
    const osmium::Box box = header.joined_boxes();
    if (!box.valid()) return std::optional<LonLatBox>();
    return std::optional<LonLatBox>(LonLatBox{box.bottom_left().lon(), box.bottom_left().lat(),
                                              box.top_right().lon(), box.top_right().lat()});
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(
        absl::StrCat(file.string(), ": reading its header: ", e.what()));
  }
}

RegionLocator::RegionLocator(std::vector<Entry> entries) : entries_(std::move(entries)) {
  std::stable_sort(entries_.begin(), entries_.end(), [](const Entry& a, const Entry& b) {
    return a.area.SquareDegrees() < b.area.SquareDegrees();
  });
  std::vector<std::pair<int64_t, uint32_t>> pairs;
  for (uint32_t i = 0; i < entries_.size(); ++i) {
    const LonLatBox& box = entries_[i].area.box;
    for (int64_t lat = static_cast<int64_t>(std::floor(box.min_lat_deg));
         lat <= static_cast<int64_t>(std::floor(box.max_lat_deg)); ++lat) {
      for (int64_t lon = static_cast<int64_t>(std::floor(box.min_lon_deg));
           lon <= static_cast<int64_t>(std::floor(box.max_lon_deg)); ++lon) {
        pairs.emplace_back(CellKey(lon, lat), i);
      }
    }
  }
  std::sort(pairs.begin(), pairs.end());
  for (const auto& [key, index] : pairs) {
    if (cells_.empty() || cells_.back().first != key) cells_.push_back({key, {}});
    cells_.back().second.push_back(index);
  }
}

std::optional<std::string> RegionLocator::Find(const geo::LonLat& point) const {
  const int64_t key = CellKey(static_cast<int64_t>(std::floor(point.lon_deg)),
                              static_cast<int64_t>(std::floor(point.lat_deg)));
  auto cell = std::lower_bound(
      cells_.begin(), cells_.end(), key,
      [](const std::pair<int64_t, std::vector<uint32_t>>& c, int64_t k) { return c.first < k; });
  if (cell == cells_.end() || cell->first != key) return std::nullopt;
  // Entries are listed in ascending order, which is ascending area: the first hit is the smallest.
  for (uint32_t index : cell->second) {
    if (entries_[index].area.Contains(point)) return entries_[index].name;
  }
  return std::nullopt;
}

}  // namespace hivt::map

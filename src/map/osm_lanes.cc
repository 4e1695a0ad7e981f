// OSM lane features: one batched PROJ call for all way nodes, then per way orientation, splitting
// at missing nodes, collapsing repeated positions, 1.5 m piece counts and marker flags.
#include "map/osm_lanes.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include <absl/strings/str_cat.h>

#include "common/status_macros.h"

namespace hivt::map {
namespace {

// Markers sorted by x: a point's candidates are one binary search and a short scan away. Marker
// counts are small (tens to a few thousand per file), so this beats a grid on build cost. An
// edge first narrows them to those near its box (NearBox), most often none, so that a country's
// hundreds of millions of pieces are not each a search of every marker.
class MarkerLookup {
 public:
  MarkerLookup(const std::vector<OsmMarker>& markers, double radius_m)
      : radius_m_(radius_m), radius_sq_m2_(radius_m * radius_m) {
    points_.reserve(markers.size());
    for (const OsmMarker& marker : markers) points_.push_back(marker.position_city_m);
    std::sort(points_.begin(), points_.end(),
              [](const Point2& a, const Point2& b) { return a.x_m < b.x_m; });
  }

  // The markers, by x, that AnyWithin can find for a point of the box [lo, hi]: those within the
  // radius and a metre of it (the metre covers the rounding of points interpolated on an edge).
  void NearBox(const Point2& lo, const Point2& hi, std::vector<Point2>& near) const {
    near.clear();
    const double reach_m = radius_m_ + 1.0;
    auto it = std::lower_bound(points_.begin(), points_.end(), lo.x_m - reach_m,
                               [](const Point2& p, double x_m) { return p.x_m < x_m; });
    for (; it != points_.end() && it->x_m <= hi.x_m + reach_m; ++it) {
      if (it->y_m >= lo.y_m - reach_m && it->y_m <= hi.y_m + reach_m) near.push_back(*it);
    }
  }

  // Inclusive: docs/spec/osm_map.md section 7 flags a point "<= 10 m" from a marker. `near`:
  // NearBox of a box holding `point`; the markers it leaves out are farther than the radius.
  bool AnyWithin(const std::vector<Point2>& near, const Point2& point) const {
    auto it = std::lower_bound(near.begin(), near.end(), point.x_m - radius_m_,
                               [](const Point2& p, double x_m) { return p.x_m < x_m; });
    for (; it != near.end() && it->x_m <= point.x_m + radius_m_; ++it) {
      const double dx = it->x_m - point.x_m;
      const double dy = it->y_m - point.y_m;
      if (dx * dx + dy * dy <= radius_sq_m2_) return true;
    }
    return false;
  }

 private:
  double radius_m_;
  double radius_sq_m2_;
  std::vector<Point2> points_;
};

// Section 5: n = max(1, ceil(d / spacing)), minus 1e-9 so that an edge whose length is a multiple
// of the spacing up to floating-point noise is not cut once more.
uint32_t PiecesOf(const Point2& a, const Point2& b, double spacing_m) {
  const double d = std::hypot(b.x_m - a.x_m, b.y_m - a.y_m);
  const double n = std::ceil(d / spacing_m - 1e-9);
  return n < 1.0 ? 1 : static_cast<uint32_t>(n);
}

// One run of distinct consecutive vertices as a polyline cut at the spacing, its segments flagged.
LanePolyline MakePolyline(int64_t way_id, OsmDirection direction, const std::vector<Point2>& run,
                          int first_segment_index, const OsmLaneOptions& options,
                          const MarkerLookup& markers) {
  LanePolyline line;
  line.id = way_id;
  line.first_segment_index = first_segment_index;
  line.oneway = direction != OsmDirection::kTwoWay;
  line.points_city_m = run;
  line.edge_pieces = PiecesPerEdge(run, options.spacing_m);
  // A segment carries the flag of its start point (section 7).
  line.segment_is_intersection.reserve(line.NumSegments());
  std::vector<Point2> near;
  for (size_t e = 0; e < line.edge_pieces.size(); ++e) {
    const Point2& a = run[e];
    const Point2& b = run[e + 1];
    markers.NearBox(Point2{std::min(a.x_m, b.x_m), std::min(a.y_m, b.y_m)},
                    Point2{std::max(a.x_m, b.x_m), std::max(a.y_m, b.y_m)}, near);
    if (near.empty()) {
      line.segment_is_intersection.resize(line.segment_is_intersection.size() +
                                          line.edge_pieces[e]);
      continue;
    }
    for (uint32_t k = 0; k < line.edge_pieces[e]; ++k) {
      const Point2 start = PointAlongEdge(a, b, k, line.edge_pieces[e]);
      line.segment_is_intersection.push_back(markers.AnyWithin(near, start) ? 1 : 0);
    }
  }
  return line;
}

int64_t ResidentBytes(const OsmLanes& lanes) {
  size_t bytes = sizeof(OsmLanes) + lanes.polylines.capacity() * sizeof(LanePolyline) +
                 lanes.markers.capacity() * sizeof(OsmMarker) + lanes.report.file.capacity();
  for (const LanePolyline& line : lanes.polylines) {
    bytes += line.points_city_m.capacity() * sizeof(Point2) +
             line.edge_pieces.capacity() * sizeof(uint32_t) +
             line.segment_is_intersection.capacity() * sizeof(uint8_t);
  }
  return static_cast<int64_t>(bytes);
}

}  // namespace

std::vector<uint32_t> PiecesPerEdge(absl::Span<const Point2> vertices, double spacing_m) {
  std::vector<uint32_t> pieces;
  for (size_t i = 0; i + 1 < vertices.size(); ++i) {
    pieces.push_back(PiecesOf(vertices[i], vertices[i + 1], spacing_m));
  }
  return pieces;
}

absl::Status OsmLaneOptions::Validate() const {
  if (!(spacing_m > 0.0) || !std::isfinite(spacing_m)) {
    return absl::InvalidArgumentError(absl::StrCat("spacing_m: must be positive, got ", spacing_m));
  }
  if (!(marker_radius_m >= 0.0) || !std::isfinite(marker_radius_m)) {
    return absl::InvalidArgumentError(
        absl::StrCat("marker_radius_m: must be non-negative, got ", marker_radius_m));
  }
  return absl::OkStatus();
}

absl::StatusOr<OsmLanes> BuildOsmLanes(const OsmRoadNetwork& network, geo::CityFrame& frame,
                                       const OsmLaneOptions& options) {
  HIVT_RETURN_IF_ERROR(options.Validate());
  const std::string& file = network.report.file;
  OsmLanes lanes;
  lanes.report = network.report;

  // Section 4: every present way node and every marker into the city frame, one batch each.
  std::vector<geo::LonLat> wgs84;
  wgs84.reserve(network.way_nodes.size());
  for (const OsmWayNode& node : network.way_nodes) {
    if (node.present()) wgs84.push_back(geo::LonLat{node.lon_deg, node.lat_deg});
  }
  std::vector<geo::CityPoint> city(wgs84.size());
  if (absl::Status status = frame.ToCity(wgs84, absl::MakeSpan(city)); !status.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat(file, ": way node outside city frame: ", status.message()));
  }
  wgs84.clear();
  for (const OsmMarkerNode& marker : network.markers) {
    wgs84.push_back(geo::LonLat{marker.lon_deg, marker.lat_deg});
  }
  std::vector<geo::CityPoint> marker_city(wgs84.size());
  if (absl::Status status = frame.ToCity(wgs84, absl::MakeSpan(marker_city)); !status.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat(file, ": marker node outside city frame: ", status.message()));
  }
  std::vector<geo::LonLat>().swap(wgs84);
  lanes.markers.reserve(network.markers.size());
  for (size_t i = 0; i < network.markers.size(); ++i) {
    lanes.markers.push_back(
        OsmMarker{network.markers[i].id, Point2{marker_city[i].x_m, marker_city[i].y_m}});
  }
  const MarkerLookup markers(lanes.markers, options.marker_radius_m);

  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  size_t next_city = 0;          // walks `city` in step with network.way_nodes
  std::vector<Point2> oriented;  // one way's nodes in traffic order, NaN where missing
  std::vector<Point2> run;       // distinct consecutive present nodes
  for (const OsmRoadWay& way : network.ways) {
    oriented.clear();
    for (uint32_t i = 0; i < way.num_nodes; ++i) {
      if (network.way_nodes[way.first_node + i].present()) {
        const geo::CityPoint& p = city[next_city++];
        oriented.push_back(Point2{p.x_m, p.y_m});
      } else {
        oriented.push_back(Point2{kNaN, kNaN});
      }
    }
    // Section 6: oneway=-1 reverses the node list first, so segments point along the traffic.
    if (way.direction == OsmDirection::kReverse) std::reverse(oriented.begin(), oriented.end());

    // Section 3: split at every missing node; runs are never bridged. Segment indices keep
    // counting along the way across the runs (section 5).
    int next_segment = 0;
    run.clear();
    auto flush = [&] {
      if (run.size() >= 2) {
        lanes.polylines.push_back(
            MakePolyline(way.id, way.direction, run, next_segment, options, markers));
        next_segment += static_cast<int>(lanes.polylines.back().NumSegments());
      }
      run.clear();
    };
    for (const Point2& p : oriented) {
      if (std::isnan(p.x_m)) {
        flush();
      } else if (run.empty() || p.x_m != run.back().x_m || p.y_m != run.back().y_m) {
        run.push_back(p);  // repeated references and duplicated coordinates collapse to one
      }
    }
    flush();
  }

  lanes.polylines.shrink_to_fit();
  lanes.report.num_polylines = static_cast<int64_t>(lanes.polylines.size());
  for (const LanePolyline& line : lanes.polylines) {
    lanes.report.num_points += static_cast<int64_t>(line.NumSegments() + 1);
    lanes.report.num_segments += static_cast<int64_t>(line.segment_is_intersection.size());
    lanes.report.num_intersection_segments +=
        std::count(line.segment_is_intersection.begin(), line.segment_is_intersection.end(), 1);
  }
  lanes.report.resident_bytes = ResidentBytes(lanes);
  return lanes;
}

absl::StatusOr<OsmLanes> LoadOsmLanes(const std::filesystem::path& file, geo::CityFrame& frame,
                                      const OsmLaneOptions& options) {
  HIVT_ASSIGN_OR_RETURN(OsmRoadNetwork network, ReadOsmRoadNetwork(file));
  return BuildOsmLanes(network, frame, options);
}

}  // namespace hivt::map

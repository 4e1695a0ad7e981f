// RoadGraph: the lanes of a real map as a directed graph that synthetic traffic drives on. HD maps
// give it directly (lane segments, successors, neighbours); OSM ways are cut at the nodes they
// share and joined where one piece ends and another starts, with two-way roads split into one
// lane per direction, offset to the right of the way.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "map/hd_map_loader.h"
#include "map/lane_polyline.h"
#include "map/osm_lanes.h"

namespace hivt::traffic {

enum class LaneUse { kVehicle, kBus, kBike };

struct RoadLane {
  int64_t source_id = 0;  // HD lane segment id or OSM way id
  LaneUse use = LaneUse::kVehicle;
  std::vector<map::Point2> points_city_m;  // along the direction of travel, consecutive distinct
  std::vector<double> arc_m;               // distance from the first point, per point
  double width_m = 3.5;
  bool is_intersection = false;
  // Where a signal or stop sign may hold traffic on this lane: an HD lane entering an
  // intersection stops at its end, an OSM lane where its flagged (near-marker) part begins.
  std::optional<double> stop_line_arc_m;
  std::vector<int> successors;  // indices into RoadGraph::lanes
  int left_neighbor = -1;       // same-direction neighbours (lane changes), -1 none
  int right_neighbor = -1;
  double max_curvature_per_m = 0.0;  // of the centreline, for the speed through it

  double length_m() const { return arc_m.back(); }
};

struct LanePose {
  map::Point2 position_city_m;
  double heading_rad = 0.0;  // direction of travel at that point
};

// The point `arc_m` along `lane`, `left_m` to the left of it (negative: right). Before the start
// and past the end the lane continues straight along its first / last segment.
LanePose PoseAlong(const RoadLane& lane, double arc_m, double left_m);

// The arc and signed left offset of the lane point nearest to `point`.
struct LaneProjection {
  double arc_m = 0.0;
  double left_m = 0.0;
  double distance_m = 0.0;
};
LaneProjection ProjectOnto(const RoadLane& lane, const map::Point2& point);

struct RoadGraph {
  std::vector<RoadLane> lanes;
};

// Every lane segment of `map`; neighbours pointing the other way are dropped.
RoadGraph RoadGraphFromHdMap(const map::HdMap& map);

struct OsmGraphOptions {
  double lane_width_m = 3.5;  // per direction; two-way lanes sit half of it right of the way
};

// Every polyline of `lanes`, resampled at its segments, cut at vertices other polylines share.
RoadGraph RoadGraphFromOsm(const map::OsmLanes& lanes, const OsmGraphOptions& options = {});

}  // namespace hivt::traffic

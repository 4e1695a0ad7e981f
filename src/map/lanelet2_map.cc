#include "map/lanelet2_map.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <limits>
#include <optional>
#include <set>
#include <unordered_map>
#include <utility>

#include <absl/strings/ascii.h>
#include <absl/strings/numbers.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/strip.h>
#include <absl/time/clock.h>
#include <absl/time/time.h>
#include <osmium/io/any_input.hpp>
#include <osmium/io/xml_input.hpp>
#include <osmium/osm/location.hpp>
#include <osmium/osm/node.hpp>
#include <osmium/osm/relation.hpp>
#include <osmium/osm/way.hpp>

#include "common/error_reason.h"
#include "common/sha256.h"
#include "common/status_macros.h"
#include "geo/mgrs.h"
#include "geo/utm_frame.h"
#include "map/osm_region.h"

namespace hivt::map {
namespace {

// ---- What the file holds, as read ----

struct RawNode {
  double lon_deg = 0.0;
  double lat_deg = 0.0;
  bool valid_location = false;
  std::optional<double> local_x_m;
  std::optional<double> local_y_m;
  std::optional<double> ele_m;
  int local_frame = -1;  // index into RawMap::local_frames, or -1
};

struct RawLanelet {
  int64_t id = 0;
  std::vector<int64_t> left_ways;
  std::vector<int64_t> right_ways;
  std::vector<int64_t> regulatory_elements;
  std::string subtype;
  std::string turn_direction;
  std::string one_way;
};

struct RawRegulatoryElement {
  std::string subtype;
  std::vector<int64_t> right_of_way_lanelets;  // roles right_of_way and yield
};

struct RawMap {
  std::unordered_map<int64_t, RawNode> nodes;
  std::unordered_map<int64_t, std::vector<int64_t>> ways;
  std::vector<RawLanelet> lanelets;
  std::unordered_map<int64_t, RawRegulatoryElement> regulatory_elements;
  // The frames nodes declare for their local_x / local_y: "mgrs:<square>" or "city:<code>".
  std::vector<std::string> local_frames;
  std::unordered_map<std::string, int> local_frame_index;
  int64_t num_relations = 0;
  std::optional<int64_t> first_node;
};

// A tag's value parsed as a finite number, or an error naming the node.
absl::StatusOr<double> NodeNumber(int64_t node, const char* key, const char* value) {
  double number = 0.0;
  if (!absl::SimpleAtod(value, &number) || !std::isfinite(number)) {
    return InvalidArgument(
        ErrorReason::kInvalidMap, absl::StrCat("node ", node),
        absl::StrCat(key, " \"", absl::string_view(value).substr(0, 64), "\" is not a number"));
  }
  return number;
}

// "54SVE037737" -> "54SVE": local_x / local_y are metres from the 100 km square's corner.
std::optional<std::string> MgrsSquare(absl::string_view code) {
  size_t digits = 0;
  while (digits < code.size() && digits < 2 && absl::ascii_isdigit(code[digits])) ++digits;
  if (digits == 0 || code.size() < digits + 3) return std::nullopt;
  for (size_t i = digits; i < digits + 3; ++i) {
    if (!absl::ascii_isalpha(code[i])) return std::nullopt;
  }
  return absl::AsciiStrToUpper(code.substr(0, digits + 3));
}

class RawMapReader {
 public:
  absl::Status Node(const osmium::Node& node) {
    RawNode raw;
    const osmium::Location location = node.location();
    raw.valid_location = location.valid();
    if (raw.valid_location) {
      raw.lon_deg = location.lon_without_check();
      raw.lat_deg = location.lat_without_check();
    }
    std::optional<std::string> frame;
    for (const osmium::Tag& tag : node.tags()) {
      const absl::string_view key = tag.key();
      if (key == "local_x") {
        HIVT_ASSIGN_OR_RETURN(raw.local_x_m, NodeNumber(node.id(), tag.key(), tag.value()));
      } else if (key == "local_y") {
        HIVT_ASSIGN_OR_RETURN(raw.local_y_m, NodeNumber(node.id(), tag.key(), tag.value()));
      } else if (key == "ele") {
        HIVT_ASSIGN_OR_RETURN(raw.ele_m, NodeNumber(node.id(), tag.key(), tag.value()));
      } else if (key == "mgrs_code") {
        if (std::optional<std::string> square = MgrsSquare(tag.value())) {
          frame = absl::StrCat("mgrs:", *square);
        }
      } else if (key == "city_frame") {
        frame = absl::StrCat("city:", tag.value());
      }
    }
    if (frame.has_value()) {
      const auto [it, added] =
          map_.local_frame_index.emplace(*frame, static_cast<int>(map_.local_frames.size()));
      if (added) map_.local_frames.push_back(*frame);
      raw.local_frame = it->second;
    }
    if (!map_.first_node.has_value()) map_.first_node = node.id();
    map_.nodes.insert_or_assign(node.id(), raw);
    return absl::OkStatus();
  }

  void Way(const osmium::Way& way) {
    std::vector<int64_t>& refs = map_.ways[way.id()];
    refs.clear();
    refs.reserve(way.nodes().size());
    for (const osmium::NodeRef& ref : way.nodes()) refs.push_back(ref.ref());
  }

  void Relation(const osmium::Relation& relation) {
    ++map_.num_relations;
    const char* type = relation.tags()["type"];
    if (type == nullptr) return;
    const absl::string_view kind = type;
    if (kind == "lanelet") {
      RawLanelet lanelet;
      lanelet.id = relation.id();
      const char* subtype = relation.tags()["subtype"];
      lanelet.subtype = subtype != nullptr && *subtype != '\0' ? subtype : "road";
      if (const char* turn = relation.tags()["turn_direction"]) lanelet.turn_direction = turn;
      if (const char* one_way = relation.tags()["one_way"]) lanelet.one_way = one_way;
      for (const osmium::RelationMember& member : relation.members()) {
        const absl::string_view role = member.role();
        if (role == "left" || role == "right") {
          // A bound that is not a way is as missing as an absent one.
          std::vector<int64_t>& ways = role == "left" ? lanelet.left_ways : lanelet.right_ways;
          ways.push_back(member.type() == osmium::item_type::way ? member.ref() : 0);
        } else if (role == "regulatory_element" && member.type() == osmium::item_type::relation) {
          lanelet.regulatory_elements.push_back(member.ref());
        }
      }
      map_.lanelets.push_back(std::move(lanelet));
    } else if (kind == "regulatory_element") {
      RawRegulatoryElement element;
      if (const char* subtype = relation.tags()["subtype"]) element.subtype = subtype;
      for (const osmium::RelationMember& member : relation.members()) {
        const absl::string_view role = member.role();
        if ((role == "right_of_way" || role == "yield") &&
            member.type() == osmium::item_type::relation) {
          element.right_of_way_lanelets.push_back(member.ref());
        }
      }
      map_.regulatory_elements.insert_or_assign(relation.id(), std::move(element));
    }
  }

  RawMap& map() { return map_; }

 private:
  RawMap map_;
};

// Bytes over the bound, or XML nested deeper than it, before expat sees them. Only element
// nesting counts: processing instructions, comments and declarations are skipped, and quoted
// attribute values may hold '>'.
absl::Status CheckXmlShape(absl::string_view xml, const Lanelet2Options& options) {
  if (xml.size() > options.max_bytes) {
    return InvalidArgument(
        ErrorReason::kInvalidMap, "osm_xml",
        absl::StrCat(xml.size(), " bytes, over the limit of ", options.max_bytes));
  }
  int depth = 0;
  for (size_t at = 0; at < xml.size(); ++at) {
    if (xml[at] != '<') continue;
    if (at + 1 >= xml.size()) break;
    const char next = xml[at + 1];
    if (next == '/') {
      --depth;
      continue;
    }
    if (next == '?' || next == '!') continue;
    char quote = '\0';
    size_t end = at + 1;
    for (; end < xml.size(); ++end) {
      const char c = xml[end];
      if (quote != '\0') {
        if (c == quote) quote = '\0';
      } else if (c == '"' || c == '\'') {
        quote = c;
      } else if (c == '>') {
        break;
      }
    }
    const bool self_closing = end < xml.size() && xml[end - 1] == '/';
    if (!self_closing && ++depth > options.max_xml_depth) {
      return InvalidArgument(ErrorReason::kInvalidMap, "osm_xml",
                             absl::StrCat("elements nested deeper than ", options.max_xml_depth));
    }
    at = end;
  }
  return absl::OkStatus();
}

// The element libosmium stopped at, for its messages: the `<node id=...` (or way, relation) open
// at byte `offset`, or at the first place a bad coordinate value appears.
std::string ElementAround(absl::string_view xml, size_t offset) {
  offset = std::min(offset, xml.size());
  std::string element = "osm_xml";
  size_t nearest = 0;
  for (const absl::string_view kind : {"node", "way", "relation"}) {
    const size_t open = xml.rfind(absl::StrCat("<", kind, " "), offset);
    if (open == absl::string_view::npos || (element != "osm_xml" && open < nearest)) continue;
    const size_t id = xml.find("id=", open);
    if (id == absl::string_view::npos || id > xml.find('>', open)) continue;
    const size_t begin = id + 4;
    const size_t end = xml.find_first_of("\"'", begin);
    if (end == absl::string_view::npos) continue;
    // The innermost open element wins: the one opened last before the offset.
    element = absl::StrCat(kind, " ", xml.substr(begin, end - begin));
    nearest = open;
  }
  return element;
}

// The byte offset of line `line` (1-based).
size_t OffsetOfLine(absl::string_view xml, uint64_t line) {
  size_t at = 0;
  for (uint64_t current = 1; current < line && at != absl::string_view::npos; ++current) {
    at = xml.find('\n', at);
    if (at != absl::string_view::npos) ++at;
  }
  return at == absl::string_view::npos ? xml.size() : at;
}

// Autoware's maps write `<osm generator="...">` without the version attribute libosmium requires
// (Lanelet2's own reader does not ask for one): such an element is read as version 0.6. The bytes
// are copied only then.
std::optional<std::string> WithOsmVersion(absl::string_view xml) {
  const size_t open = xml.find("<osm");
  if (open == absl::string_view::npos) return std::nullopt;
  const size_t close = xml.find('>', open);
  if (close == absl::string_view::npos) return std::nullopt;
  if (xml.substr(open, close - open).find("version=") != absl::string_view::npos) {
    return std::nullopt;
  }
  return absl::StrCat(xml.substr(0, open + 4), " version=\"0.6\"", xml.substr(open + 4));
}

// libosmium reads the whole buffer: nodes, ways and relations, without metadata.
absl::StatusOr<RawMap> ReadRawMap(absl::string_view original) {
  const std::optional<std::string> versioned = WithOsmVersion(original);
  const absl::string_view xml = versioned.has_value() ? *versioned : original;
  RawMapReader reader;
  try {
    osmium::io::File input(xml.data(), xml.size(), "osm");
    osmium::io::Reader osm(input,
                           osmium::osm_entity_bits::node | osmium::osm_entity_bits::way |
                               osmium::osm_entity_bits::relation,
                           osmium::io::read_meta::no);
    absl::Status status;
    while (osmium::memory::Buffer buffer = osm.read()) {
      for (const osmium::OSMObject& object : buffer.select<osmium::OSMObject>()) {
        switch (object.type()) {
          case osmium::item_type::node:
            status = reader.Node(static_cast<const osmium::Node&>(object));
            break;
          case osmium::item_type::way:
            reader.Way(static_cast<const osmium::Way&>(object));
            break;
          case osmium::item_type::relation:
            reader.Relation(static_cast<const osmium::Relation&>(object));
            break;
          default:
            break;
        }
        if (!status.ok()) {
          osm.close();
          return status;
        }
      }
    }
    osm.close();
  } catch (const osmium::xml_error& e) {
    return InvalidArgument(ErrorReason::kInvalidMap, ElementAround(xml, OffsetOfLine(xml, e.line)),
                           absl::StrCat("line ", e.line, ": ", e.error_string));
  } catch (const osmium::invalid_location& e) {
    // "wrong format for coordinate: '...'": find the value to name its element.
    const absl::string_view what = e.what();
    size_t at = xml.size();
    if (const size_t quote = what.find('\''); quote != absl::string_view::npos) {
      const absl::string_view value = what.substr(quote + 1, what.rfind('\'') - quote - 1);
      if (!value.empty()) at = std::min(xml.find(value), xml.size());
    }
    return InvalidArgument(ErrorReason::kInvalidMap, ElementAround(xml, at),
                           absl::StrCat("lat / lon: ", what));
  } catch (const std::bad_alloc&) {
    return MakeError(absl::StatusCode::kResourceExhausted, ErrorReason::kInvalidMap,
                     "osm_xml: out of memory while reading");
  } catch (const std::exception& e) {
    return InvalidArgument(ErrorReason::kInvalidMap, "osm_xml",
                           absl::StrCat("cannot read as OSM XML: ", e.what()));
  }
  if (reader.map().nodes.empty() && reader.map().ways.empty() && reader.map().num_relations == 0 &&
      xml.find("<osm") == absl::string_view::npos) {
    return InvalidArgument(ErrorReason::kInvalidMap, "osm_xml", "not OSM XML (no <osm> element)");
  }
  return std::move(reader.map());
}

// ---- Geometry ----

struct BoundNode {
  int64_t id = 0;
  Point3 point;
};

using Bound = std::vector<BoundNode>;

double Length(absl::Span<const Point3> line) {
  double total = 0.0;
  for (size_t i = 1; i < line.size(); ++i) {
    total += std::hypot(line[i].x_m - line[i - 1].x_m, line[i].y_m - line[i - 1].y_m,
                        line[i].z_m - line[i - 1].z_m);
  }
  return total;
}

std::vector<Point3> PointsOf(const Bound& bound) {
  std::vector<Point3> points;
  points.reserve(bound.size());
  for (const BoundNode& node : bound) points.push_back(node.point);
  return points;
}

// Which side of the polyline `line` the point is on: > 0 left, < 0 right, by its nearest segment.
double SideOf(const Bound& line, const Point3& point) {
  double best_distance = std::numeric_limits<double>::infinity();
  double side = 0.0;
  for (size_t i = 1; i < line.size(); ++i) {
    const Point3& a = line[i - 1].point;
    const Point3& b = line[i].point;
    const double dx = b.x_m - a.x_m;
    const double dy = b.y_m - a.y_m;
    const double length_squared = dx * dx + dy * dy;
    double t = length_squared > 0.0
                   ? ((point.x_m - a.x_m) * dx + (point.y_m - a.y_m) * dy) / length_squared
                   : 0.0;
    t = std::clamp(t, 0.0, 1.0);
    const double distance = std::hypot(point.x_m - (a.x_m + t * dx), point.y_m - (a.y_m + t * dy));
    if (distance < best_distance) {
      best_distance = distance;
      side = dx * (point.y_m - a.y_m) - dy * (point.x_m - a.x_m);
    }
  }
  return side;
}

const Point3& MiddleOf(const Bound& bound) { return bound[bound.size() / 2].point; }

// Bound ways are digitised in either direction; the lanelet runs so that its left bound lies on
// the left of its right bound and the other way round (Lanelet2's own reading of a relation).
void AlignBounds(Bound& left, Bound& right) {
  if (SideOf(left, MiddleOf(right)) > 0.0) std::reverse(left.begin(), left.end());
  if (SideOf(right, MiddleOf(left)) < 0.0) std::reverse(right.begin(), right.end());
}

// `line` cut at arc-length fractions k / pieces into `pieces` runs; consecutive runs share their
// cut point. One piece is the line as it is.
std::vector<std::vector<Point3>> CutIntoPieces(const std::vector<Point3>& line, int pieces) {
  if (pieces <= 1) return {line};
  std::vector<double> cumulative(line.size(), 0.0);
  for (size_t i = 1; i < line.size(); ++i) {
    cumulative[i] =
        cumulative[i - 1] + std::hypot(line[i].x_m - line[i - 1].x_m, line[i].y_m - line[i - 1].y_m,
                                       line[i].z_m - line[i - 1].z_m);
  }
  const double total = cumulative.back();
  auto point_at = [&](double s, size_t& segment) {
    while (segment + 2 < line.size() && cumulative[segment + 1] < s) ++segment;
    const double span = cumulative[segment + 1] - cumulative[segment];
    const double t = span > 0.0 ? std::clamp((s - cumulative[segment]) / span, 0.0, 1.0) : 0.0;
    const Point3& a = line[segment];
    const Point3& b = line[segment + 1];
    return Point3{a.x_m + t * (b.x_m - a.x_m), a.y_m + t * (b.y_m - a.y_m),
                  a.z_m + t * (b.z_m - a.z_m)};
  };
  std::vector<std::vector<Point3>> runs(pieces);
  size_t segment = 0;
  runs[0].push_back(line.front());
  for (int k = 1; k <= pieces; ++k) {
    const double s = total * static_cast<double>(k) / static_cast<double>(pieces);
    // Vertices strictly inside the piece, then its end.
    size_t vertex = segment + 1;
    while (vertex + 1 < line.size() && cumulative[vertex] < s) {
      runs[k - 1].push_back(line[vertex]);
      ++vertex;
    }
    const Point3 cut = k == pieces ? line.back() : point_at(s, segment);
    runs[k - 1].push_back(cut);
    if (k < pieces) runs[k].push_back(cut);
    segment = std::max(segment, vertex - 1);
  }
  return runs;
}

struct Point2Pair {
  Point2 a;
  Point2 b;
};

double Cross(const Point2& o, const Point2& a, const Point2& b) {
  return (a.x_m - o.x_m) * (b.y_m - o.y_m) - (a.y_m - o.y_m) * (b.x_m - o.x_m);
}

// Proper crossing: each segment's ends strictly on either side of the other.
bool SegmentsCross(const Point2& p1, const Point2& p2, const Point2& q1, const Point2& q2) {
  const double d1 = Cross(q1, q2, p1);
  const double d2 = Cross(q1, q2, p2);
  const double d3 = Cross(p1, p2, q1);
  const double d4 = Cross(p1, p2, q2);
  return ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0)) &&
         ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0));
}

bool PolylinesCross(const std::vector<Point2>& a, const std::vector<Point2>& b) {
  for (size_t i = 1; i < a.size(); ++i) {
    for (size_t j = 1; j < b.size(); ++j) {
      if (SegmentsCross(a[i - 1], a[i], b[j - 1], b[j])) return true;
    }
  }
  return false;
}

// ---- Lanes ----

bool DefaultOneWay(absl::string_view subtype) {
  return subtype != "walkway" && subtype != "shared_walkway" && subtype != "crosswalk" &&
         subtype != "stairs";
}

absl::StatusOr<bool> OneWayOf(const RawLanelet& lanelet) {
  if (lanelet.one_way.empty()) return DefaultOneWay(lanelet.subtype);
  const std::string value = absl::AsciiStrToLower(lanelet.one_way);
  if (value == "yes" || value == "true" || value == "1") return true;
  if (value == "no" || value == "false" || value == "0") return false;
  return InvalidArgument(
      ErrorReason::kInvalidMap, absl::StrCat("relation ", lanelet.id),
      absl::StrCat("one_way \"", lanelet.one_way.substr(0, 32), "\": expected yes or no"));
}

LaneType LaneTypeOfSubtype(absl::string_view subtype) {
  if (subtype == "bicycle_lane") return LaneType::kBike;
  if (subtype == "bus_lane") return LaneType::kBus;
  if (subtype == "road" || subtype == "highway" || subtype == "road_shoulder" ||
      subtype == "emergency_lane" || subtype == "play_street" || subtype == "exit") {
    return LaneType::kVehicle;
  }
  return LaneType::kOther;
}

// A directed lane: a kept lanelet in its direction, or the opposite direction of a two-way one.
struct DirectedLane {
  int64_t lane_id = 0;  // the lanelet id, or its opposite_lane_id for the opposite direction
  size_t lanelet = 0;   // index into the lanelets
  Bound left;
  Bound right;
  std::vector<Point2> centerline;  // all pieces, joined
  std::vector<LanePolyline> pieces;
  double min_x = 0, min_y = 0, max_x = 0, max_y = 0;
};

bool SharesBound(const LaneletInfo& a, const LaneletInfo& b) {
  return a.left_way == b.left_way || a.left_way == b.right_way || a.right_way == b.left_way ||
         a.right_way == b.right_way;
}

std::pair<int64_t, int64_t> StartKey(const DirectedLane& lane) {
  return {lane.left.front().id, lane.right.front().id};
}
std::pair<int64_t, int64_t> EndKey(const DirectedLane& lane) {
  return {lane.left.back().id, lane.right.back().id};
}

struct PairHash {
  size_t operator()(const std::pair<int64_t, int64_t>& key) const {
    return std::hash<int64_t>{}(key.first) * 31 + std::hash<int64_t>{}(key.second);
  }
};

// is_intersection by the rules of docs/maps.md, per lanelet.
void MarkIntersections(std::vector<DirectedLane>& lanes, std::vector<LaneletInfo>& lanelets,
                       const std::unordered_map<int64_t, RawRegulatoryElement>& elements) {
  auto mark = [&lanelets](size_t lanelet, IntersectionRule rule) {
    LaneletInfo& info = lanelets[lanelet];
    if (!info.kept || info.is_intersection) return;
    info.is_intersection = true;
    info.intersection_rule = rule;
  };
  const bool tags_turns = std::any_of(lanelets.begin(), lanelets.end(), [](const LaneletInfo& l) {
    return l.kept && !l.turn_direction.empty();
  });
  if (tags_turns) {
    for (size_t i = 0; i < lanelets.size(); ++i) {
      if (!lanelets[i].turn_direction.empty()) mark(i, IntersectionRule::kTurnDirection);
    }
    return;
  }
  std::unordered_map<int64_t, size_t> index_of_id;
  for (size_t i = 0; i < lanelets.size(); ++i) index_of_id.emplace(lanelets[i].id, i);

  // Right of way: the element's lanelets, and the lanelets referencing it.
  for (size_t i = 0; i < lanelets.size(); ++i) {
    for (const int64_t element_id : lanelets[i].regulatory_elements) {
      const auto element = elements.find(element_id);
      if (element == elements.end() || element->second.subtype != "right_of_way") {
        continue;
      }
      mark(i, IntersectionRule::kRightOfWay);
      for (const int64_t member : element->second.right_of_way_lanelets) {
        if (const auto it = index_of_id.find(member); it != index_of_id.end()) {
          mark(it->second, IntersectionRule::kRightOfWay);
        }
      }
    }
  }

  std::unordered_multimap<std::pair<int64_t, int64_t>, size_t, PairHash> starting_at;
  std::unordered_multimap<std::pair<int64_t, int64_t>, size_t, PairHash> ending_at;
  for (size_t k = 0; k < lanes.size(); ++k) {
    starting_at.emplace(StartKey(lanes[k]), k);
    ending_at.emplace(EndKey(lanes[k]), k);
  }
  // Traffic lights: the lanes that start where a lane governed by one ends (its stop line).
  for (const DirectedLane& lane : lanes) {
    const LaneletInfo& info = lanelets[lane.lanelet];
    if (std::find(info.traffic_control.begin(), info.traffic_control.end(), "traffic_light") ==
        info.traffic_control.end()) {
      continue;
    }
    const auto [begin, end] = starting_at.equal_range(EndKey(lane));
    for (auto it = begin; it != end; ++it) {
      mark(lanes[it->second].lanelet, IntersectionRule::kTrafficLight);
    }
  }

  auto next_to = [&](const DirectedLane& a, const DirectedLane& b) {
    return a.lanelet == b.lanelet || SharesBound(lanelets[a.lanelet], lanelets[b.lanelet]) ||
           StartKey(a) == EndKey(b) || StartKey(b) == EndKey(a) ||
           a.left.back().id == b.left.front().id || a.right.back().id == b.right.front().id ||
           b.left.back().id == a.left.front().id || b.right.back().id == a.right.front().id;
  };
  // Crossings, over a grid of the lanes' boxes.
  constexpr double kCellM = 50.0;
  std::unordered_map<std::pair<int64_t, int64_t>, std::vector<size_t>, PairHash> cells;
  for (size_t k = 0; k < lanes.size(); ++k) {
    const DirectedLane& lane = lanes[k];
    for (auto ix = static_cast<int64_t>(std::floor(lane.min_x / kCellM));
         ix <= static_cast<int64_t>(std::floor(lane.max_x / kCellM)); ++ix) {
      for (auto iy = static_cast<int64_t>(std::floor(lane.min_y / kCellM));
           iy <= static_cast<int64_t>(std::floor(lane.max_y / kCellM)); ++iy) {
        cells[{ix, iy}].push_back(k);
      }
    }
  }
  std::set<std::pair<size_t, size_t>> tested;
  for (const auto& [cell, members] : cells) {
    for (size_t i = 0; i < members.size(); ++i) {
      for (size_t j = i + 1; j < members.size(); ++j) {
        const DirectedLane& a = lanes[members[i]];
        const DirectedLane& b = lanes[members[j]];
        if (a.max_x < b.min_x || b.max_x < a.min_x || a.max_y < b.min_y || b.max_y < a.min_y) {
          continue;
        }
        if (!tested.emplace(std::minmax(members[i], members[j])).second || next_to(a, b)) continue;
        if (PolylinesCross(a.centerline, b.centerline)) {
          mark(a.lanelet, IntersectionRule::kCrossing);
          mark(b.lanelet, IntersectionRule::kCrossing);
        }
      }
    }
  }
  // Merges: two lanes, not beside each other, that end where one lane starts.
  for (const DirectedLane& lane : lanes) {
    const auto [begin, end] = ending_at.equal_range(StartKey(lane));
    std::vector<size_t> predecessors;
    for (auto it = begin; it != end; ++it) predecessors.push_back(it->second);
    for (size_t i = 0; i < predecessors.size(); ++i) {
      for (size_t j = i + 1; j < predecessors.size(); ++j) {
        const DirectedLane& a = lanes[predecessors[i]];
        const DirectedLane& b = lanes[predecessors[j]];
        if (a.lanelet == b.lanelet || SharesBound(lanelets[a.lanelet], lanelets[b.lanelet])) {
          continue;
        }
        mark(a.lanelet, IntersectionRule::kMerge);
        mark(b.lanelet, IntersectionRule::kMerge);
      }
    }
  }
}

// The frame a node's local_x / local_y are in, by its declaration.
absl::StatusOr<geo::CityFrameParams> DeclaredFrame(absl::string_view declaration) {
  const bool mgrs = absl::ConsumePrefix(&declaration, "mgrs:");
  absl::ConsumePrefix(&declaration, "city:");
  const std::string_view name(declaration.data(), declaration.size());
  return mgrs ? geo::MgrsFrame(name) : geo::FindAv2CityFrame(name);
}

class Lanelet2Builder {
 public:
  Lanelet2Builder(RawMap raw, const geo::CityFrameParams& frame, const Lanelet2Options& options)
      : raw_(std::move(raw)), frame_(frame), options_(options) {}

  absl::StatusOr<Lanelet2Map> Build() {
    Lanelet2Map map;
    map.frame = frame_;
    Lanelet2Report& report = map.report;
    report.num_nodes = static_cast<int64_t>(raw_.nodes.size());
    report.num_ways = static_cast<int64_t>(raw_.ways.size());
    report.num_relations = raw_.num_relations;
    report.num_lanelets = static_cast<int64_t>(raw_.lanelets.size());
    report.num_regulatory_elements = static_cast<int64_t>(raw_.regulatory_elements.size());

    std::sort(raw_.lanelets.begin(), raw_.lanelets.end(),
              [](const RawLanelet& a, const RawLanelet& b) { return a.id < b.id; });
    for (size_t i = 1; i < raw_.lanelets.size(); ++i) {
      if (raw_.lanelets[i].id == raw_.lanelets[i - 1].id) {
        return InvalidArgument(ErrorReason::kInvalidMap,
                               absl::StrCat("relation ", raw_.lanelets[i].id), "appears twice");
      }
    }
    ResolveLocalFrames();

    const std::set<std::string> kept_subtypes(options_.lane_subtypes.begin(),
                                              options_.lane_subtypes.end());
    struct Bounds {
      Bound left;
      Bound right;
    };
    std::vector<std::optional<Bounds>> bounds_of;
    for (const RawLanelet& raw : raw_.lanelets) {
      LaneletInfo info;
      info.id = raw.id;
      info.subtype = raw.subtype;
      info.turn_direction = raw.turn_direction;
      HIVT_ASSIGN_OR_RETURN(info.one_way, OneWayOf(raw));
      ++report.lanelets_by_subtype[raw.subtype];
      const std::string element = absl::StrCat("relation ", raw.id);
      for (const auto* ways : {&raw.left_ways, &raw.right_ways}) {
        const char* role = ways == &raw.left_ways ? "left" : "right";
        if (ways->size() != 1 || ways->front() == 0) {
          return InvalidArgument(ErrorReason::kInvalidMap, element,
                                 absl::StrCat("has ", ways->size(), " ", role,
                                              " way members; a lanelet needs exactly one"));
        }
      }
      info.left_way = raw.left_ways.front();
      info.right_way = raw.right_ways.front();
      info.regulatory_elements = raw.regulatory_elements;
      for (const int64_t id : raw.regulatory_elements) {
        const auto it = raw_.regulatory_elements.find(id);
        info.traffic_control.push_back(it == raw_.regulatory_elements.end() ? "unknown"
                                                                            : it->second.subtype);
      }
      info.kept = kept_subtypes.count(raw.subtype) != 0;
      std::optional<Bounds> bounds;
      if (info.kept) {
        Bounds read;
        HIVT_ASSIGN_OR_RETURN(read.left, ReadBound(element, info.left_way));
        HIVT_ASSIGN_OR_RETURN(read.right, ReadBound(element, info.right_way));
        bounds = std::move(read);
      } else {
        // Dropped lanelets are checked as far as their members exist.
        for (const int64_t way : {info.left_way, info.right_way}) {
          if (raw_.ways.count(way) == 0) {
            return InvalidArgument(ErrorReason::kInvalidMap, element,
                                   absl::StrCat("member way ", way, " is not in the file"));
          }
        }
      }
      map.lanelets.push_back(std::move(info));
      bounds_of.push_back(std::move(bounds));
    }
    HIVT_RETURN_IF_ERROR(ProjectNodes(report));

    std::vector<DirectedLane> lanes;
    std::vector<geo::LonLat> kept_points;
    // Opposite directions are numbered on from the largest lanelet id.
    int64_t next_opposite_id = raw_.lanelets.empty() ? 1 : raw_.lanelets.back().id;
    for (size_t i = 0; i < map.lanelets.size(); ++i) {
      if (!bounds_of[i].has_value()) continue;
      LaneletInfo& info = map.lanelets[i];
      Bounds& bounds = *bounds_of[i];
      HIVT_RETURN_IF_ERROR(Place(bounds.left, kept_points));
      HIVT_RETURN_IF_ERROR(Place(bounds.right, kept_points));
      Elevate(bounds.left, bounds.right);
      AlignBounds(bounds.left, bounds.right);
      const std::vector<Point3> left = PointsOf(bounds.left);
      const std::vector<Point3> right = PointsOf(bounds.right);
      const double left_length = Length(left);
      const double right_length = Length(right);
      info.length_m = (left_length + right_length) / 2.0;
      info.pieces = std::max(1, static_cast<int>(std::ceil(std::max(left_length, right_length) /
                                                           options_.max_piece_length_m)));
      ++report.num_kept;
      if (info.pieces > 1) ++report.num_cut;
      lanes.push_back(MakeLane(info.id, i, bounds.left, bounds.right, info.pieces));
      if (!info.one_way) {
        ++report.num_two_way;
        if (next_opposite_id == std::numeric_limits<int64_t>::max()) {
          return InvalidArgument(
              ErrorReason::kInvalidMap, absl::StrCat("relation ", info.id),
              "no lane id is left above the lanelet ids for its opposite direction");
        }
        info.opposite_lane_id = ++next_opposite_id;
        Bound opposite_left(bounds.right.rbegin(), bounds.right.rend());
        Bound opposite_right(bounds.left.rbegin(), bounds.left.rend());
        lanes.push_back(MakeLane(info.opposite_lane_id, i, std::move(opposite_left),
                                 std::move(opposite_right), info.pieces));
      }
    }
    MarkIntersections(lanes, map.lanelets, raw_.regulatory_elements);

    std::unordered_map<std::pair<int64_t, int64_t>, std::vector<int64_t>, PairHash> lanes_from;
    for (const DirectedLane& lane : lanes) lanes_from[StartKey(lane)].push_back(lane.lane_id);
    for (DirectedLane& lane : lanes) {
      const LaneletInfo& info = map.lanelets[lane.lanelet];
      if (info.is_intersection) ++report.num_intersection;
      HdLaneSegment segment;
      segment.id = lane.lane_id;
      segment.lane_type = LaneTypeOfSubtype(info.subtype);
      segment.is_intersection = info.is_intersection;
      segment.left_boundary_city_m = PointsOf(lane.left);
      segment.right_boundary_city_m = PointsOf(lane.right);
      if (const auto it = lanes_from.find(EndKey(lane)); it != lanes_from.end()) {
        segment.successors = it->second;
      }
      for (LanePolyline& piece : lane.pieces) {
        piece.segment_is_intersection.assign(piece.points_city_m.size() - 1,
                                             info.is_intersection ? 1 : 0);
        map.lanes.centerlines.push_back(std::move(piece));
      }
      map.lanes.lane_segments.push_back(std::move(segment));
    }
    std::unordered_map<int64_t, size_t> lane_index;
    std::sort(map.lanes.lane_segments.begin(), map.lanes.lane_segments.end(),
              [](const HdLaneSegment& a, const HdLaneSegment& b) { return a.id < b.id; });
    for (size_t k = 0; k < map.lanes.lane_segments.size(); ++k) {
      lane_index.emplace(map.lanes.lane_segments[k].id, k);
    }
    for (const HdLaneSegment& segment : map.lanes.lane_segments) {
      for (const int64_t successor : segment.successors) {
        map.lanes.lane_segments[lane_index.at(successor)].predecessors.push_back(segment.id);
      }
    }
    std::sort(map.lanes.centerlines.begin(), map.lanes.centerlines.end(),
              [](const LanePolyline& a, const LanePolyline& b) {
                return a.id != b.id ? a.id < b.id : a.first_segment_index < b.first_segment_index;
              });
    HIVT_ASSIGN_OR_RETURN(map.lanes.index,
                          LaneIndex::Build(map.lanes.centerlines, options_.hd.index));
    HIVT_ASSIGN_OR_RETURN(map.area, AreaOf(kept_points));
    return map;
  }

 private:
  // Which declared local frames are the frame asked for.
  void ResolveLocalFrames() {
    local_frame_matches_.assign(raw_.local_frames.size(), false);
    for (size_t k = 0; k < raw_.local_frames.size(); ++k) {
      absl::StatusOr<geo::CityFrameParams> declared = DeclaredFrame(raw_.local_frames[k]);
      local_frame_matches_[k] = declared.ok() && geo::SameGrid(*declared, frame_);
    }
  }

  absl::StatusOr<Bound> ReadBound(const std::string& lanelet, int64_t way_id) {
    const auto way = raw_.ways.find(way_id);
    if (way == raw_.ways.end()) {
      return InvalidArgument(ErrorReason::kInvalidMap, lanelet,
                             absl::StrCat("member way ", way_id, " is not in the file"));
    }
    if (way->second.size() < 2) {
      return InvalidArgument(ErrorReason::kInvalidMap, absl::StrCat("way ", way_id),
                             absl::StrCat("has ", way->second.size(), " nodes; a bound needs two"));
    }
    Bound bound;
    bound.reserve(way->second.size());
    for (const int64_t node_id : way->second) {
      const auto node = raw_.nodes.find(node_id);
      if (node == raw_.nodes.end()) {
        return InvalidArgument(ErrorReason::kInvalidMap, absl::StrCat("way ", way_id),
                               absl::StrCat("node ", node_id, " is not in the file"));
      }
      if (!node->second.valid_location) {
        return InvalidArgument(ErrorReason::kInvalidMap, absl::StrCat("node ", node_id),
                               "lat / lon missing or off the globe");
      }
      bound.push_back(BoundNode{node_id, Point3{}});
      wanted_.emplace(node_id, Point3{});
    }
    return bound;
  }

  // Every wanted node in the frame: local_x / local_y when declared in it, else projected.
  absl::Status ProjectNodes(Lanelet2Report& report) {
    std::vector<int64_t> to_project;
    for (auto& [id, point] : wanted_) {
      const RawNode& node = raw_.nodes.at(id);
      if (node.local_frame >= 0 && local_frame_matches_[node.local_frame] &&
          node.local_x_m.has_value() && node.local_y_m.has_value()) {
        point = Point3{*node.local_x_m, *node.local_y_m, 0.0};
        ++report.nodes_from_local_xy;
      } else {
        to_project.push_back(id);
      }
      if (node.ele_m.has_value()) ++report.nodes_with_ele;
    }
    report.nodes_from_lat_lon = static_cast<int64_t>(to_project.size());
    if (to_project.empty()) return absl::OkStatus();
    std::sort(to_project.begin(), to_project.end());
    HIVT_ASSIGN_OR_RETURN(std::unique_ptr<geo::CityFrame> projection,
                          geo::CityFrame::Create(frame_));
    std::vector<geo::LonLat> wgs84;
    wgs84.reserve(to_project.size());
    for (const int64_t id : to_project) {
      const RawNode& node = raw_.nodes.at(id);
      wgs84.push_back(geo::LonLat{node.lon_deg, node.lat_deg});
    }
    std::vector<geo::CityPoint> city(wgs84.size());
    if (absl::Status projected = projection->ToCity(wgs84, absl::MakeSpan(city)); !projected.ok()) {
      return InvalidArgument(ErrorReason::kInvalidMap, "osm_xml",
                             absl::StrCat("a node does not project into frame ", frame_.code, ": ",
                                          projected.message()));
    }
    for (size_t k = 0; k < to_project.size(); ++k) {
      wanted_.at(to_project[k]) = Point3{city[k].x_m, city[k].y_m, 0.0};
    }
    return absl::OkStatus();
  }

  // The bound's points in the frame (z still 0), checked against the map's bounds.
  absl::Status Place(Bound& bound, std::vector<geo::LonLat>& kept_points) {
    for (BoundNode& node : bound) {
      const RawNode& raw = raw_.nodes.at(node.id);
      node.point = wanted_.at(node.id);
      if (!(std::abs(node.point.x_m) <= kMaxMapCoordinateM &&
            std::abs(node.point.y_m) <= kMaxMapCoordinateM)) {
        return InvalidArgument(
            ErrorReason::kInvalidMap, absl::StrCat("node ", node.id),
            absl::StrCat("lies ", std::max(std::abs(node.point.x_m), std::abs(node.point.y_m)),
                         " m from the origin of frame ", frame_.code, ", beyond the map limit of ",
                         kMaxMapCoordinateM, " m"));
      }
      kept_points.push_back(geo::LonLat{raw.lon_deg, raw.lat_deg});
    }
    return absl::OkStatus();
  }

  // z from `ele` when every node of both bounds has one: a lanelet half in 3D would resample its
  // bounds at different arc lengths.
  void Elevate(Bound& left, Bound& right) const {
    for (const Bound* bound : {&left, &right}) {
      for (const BoundNode& node : *bound) {
        if (!raw_.nodes.at(node.id).ele_m.has_value()) return;
      }
    }
    for (Bound* bound : {&left, &right}) {
      for (BoundNode& node : *bound) node.point.z_m = *raw_.nodes.at(node.id).ele_m;
    }
  }

  DirectedLane MakeLane(int64_t lane_id, size_t lanelet, Bound left, Bound right, int pieces) {
    DirectedLane lane;
    lane.lane_id = lane_id;
    lane.lanelet = lanelet;
    lane.left = std::move(left);
    lane.right = std::move(right);
    const int points = options_.hd.centerline_points;
    const std::vector<std::vector<Point3>> left_runs = CutIntoPieces(PointsOf(lane.left), pieces);
    const std::vector<std::vector<Point3>> right_runs = CutIntoPieces(PointsOf(lane.right), pieces);
    for (int k = 0; k < pieces; ++k) {
      LanePolyline piece;
      piece.id = lane_id;
      piece.points_city_m = LaneCenterline(left_runs[k], right_runs[k], points);
      piece.first_segment_index = k * (points - 1);
      // Consecutive pieces share their joint: it is kept once.
      const std::ptrdiff_t from = lane.centerline.empty() ? 0 : 1;
      lane.centerline.insert(lane.centerline.end(), piece.points_city_m.begin() + from,
                             piece.points_city_m.end());
      lane.pieces.push_back(std::move(piece));
    }
    lane.min_x = lane.max_x = lane.centerline.front().x_m;
    lane.min_y = lane.max_y = lane.centerline.front().y_m;
    for (const Point2& p : lane.centerline) {
      lane.min_x = std::min(lane.min_x, p.x_m);
      lane.max_x = std::max(lane.max_x, p.x_m);
      lane.min_y = std::min(lane.min_y, p.y_m);
      lane.max_y = std::max(lane.max_y, p.y_m);
    }
    return lane;
  }

  absl::StatusOr<RegionArea> AreaOf(const std::vector<geo::LonLat>& points) {
    if (points.empty()) {
      return AreaOfBox(LonLatBox{frame_.origin_lon_deg, frame_.origin_lat_deg,
                                 frame_.origin_lon_deg, frame_.origin_lat_deg});
    }
    absl::StatusOr<RegionArea> hull = ConvexHullArea(points);
    if (hull.ok()) return hull;
    return AreaOfBox(BoxOfPoints(points));
  }

  RawMap raw_;
  const geo::CityFrameParams frame_;
  const Lanelet2Options& options_;
  std::vector<bool> local_frame_matches_;
  std::unordered_map<int64_t, Point3> wanted_;  // nodes of kept bounds -> their frame position
};

}  // namespace

absl::Status Lanelet2Options::Validate() const {
  if (!(max_piece_length_m > 0.0)) {
    return InvalidArgument(ErrorReason::kInvalidMap, "lanelet2.max_piece_length_m",
                           "must be positive");
  }
  if (max_xml_depth < 2) {
    return InvalidArgument(ErrorReason::kInvalidMap, "lanelet2.max_xml_depth",
                           "must be at least 2");
  }
  return hd.Validate();
}

size_t Lanelet2Map::ApproximateBytes() const {
  size_t bytes = sizeof(*this) + lanes.ApproximateBytes() - sizeof(HdMap) +
                 lanelets.capacity() * sizeof(LaneletInfo) +
                 area.polygon.capacity() * sizeof(geo::LonLat);
  for (const LaneletInfo& info : lanelets) {
    bytes += info.subtype.capacity() + info.turn_direction.capacity() +
             info.regulatory_elements.capacity() * sizeof(int64_t) +
             info.traffic_control.capacity() * sizeof(std::string);
  }
  return bytes;
}

namespace {

// The value of attribute `name` of the element opening at `open`, or empty.
std::string AttributeOf(absl::string_view xml, size_t open, absl::string_view name) {
  const size_t close = xml.find('>', open);
  const absl::string_view element =
      xml.substr(open, close == absl::string_view::npos ? absl::string_view::npos : close - open);
  const size_t at = element.find(absl::StrCat(" ", name, "="));
  if (at == absl::string_view::npos) return "";
  const size_t begin = at + name.size() + 3;
  if (begin > element.size()) return "";
  const size_t end = element.find(element[begin - 1], begin);
  if (end == absl::string_view::npos) return "";
  return std::string(element.substr(begin, std::min<size_t>(end - begin, 64)));
}

// The frame a file's nodes declare, else one made around its first node.
absl::StatusOr<geo::CityFrameParams> OwnFrameOf(const RawMap& raw) {
  for (const std::string& declaration : raw.local_frames) {
    if (absl::StatusOr<geo::CityFrameParams> frame = DeclaredFrame(declaration); frame.ok()) {
      return frame;
    }
  }
  if (!raw.first_node.has_value() || !raw.nodes.at(*raw.first_node).valid_location) {
    return InvalidArgument(ErrorReason::kInvalidMap, "osm_xml",
                           "no node with a location to make a frame around");
  }
  const RawNode& first = raw.nodes.at(*raw.first_node);
  return geo::FrameAroundPoint(geo::LonLat{first.lon_deg, first.lat_deg}, "lanelet2");
}

absl::StatusOr<Lanelet2Map> BuildFromRaw(absl::string_view osm_xml, RawMap raw,
                                         const geo::CityFrameParams& frame,
                                         const Lanelet2Options& options) {
  HIVT_ASSIGN_OR_RETURN(Lanelet2Map map, Lanelet2Builder(std::move(raw), frame, options).Build());
  if (const size_t meta = osm_xml.find("<MetaInfo"); meta != absl::string_view::npos) {
    map.report.meta_format_version = AttributeOf(osm_xml, meta, "format_version");
    map.report.meta_map_version = AttributeOf(osm_xml, meta, "map_version");
  }
  return map;
}

}  // namespace

absl::StatusOr<Lanelet2Map> ParseLanelet2Map(absl::string_view osm_xml,
                                             const geo::CityFrameParams& frame,
                                             const Lanelet2Options& options) {
  HIVT_RETURN_IF_ERROR(options.Validate());
  HIVT_RETURN_IF_ERROR(CheckXmlShape(osm_xml, options));
  HIVT_ASSIGN_OR_RETURN(RawMap raw, ReadRawMap(osm_xml));
  return BuildFromRaw(osm_xml, std::move(raw), frame, options);
}

absl::StatusOr<Lanelet2Map> LoadLanelet2File(const std::filesystem::path& path,
                                             const geo::CityFrameParams& frame,
                                             const Lanelet2Options& options) {
  std::error_code error;
  const uintmax_t size = std::filesystem::file_size(path, error);
  if (error) {
    return MakeError(absl::StatusCode::kNotFound, ErrorReason::kMapUnavailable,
                     absl::StrCat(path.string(), ": cannot open: ", error.message()));
  }
  if (size > options.max_bytes) {
    return InvalidArgument(ErrorReason::kInvalidMap, path.string(),
                           absl::StrCat(size, " bytes, over the limit of ", options.max_bytes));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return MakeError(absl::StatusCode::kNotFound, ErrorReason::kMapUnavailable,
                     absl::StrCat(path.string(), ": cannot open"));
  }
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  absl::StatusOr<Lanelet2Map> map = ParseLanelet2Map(bytes, frame, options);
  if (!map.ok()) {
    return MakeError(map.status().code(), ReasonOf(map.status()),
                     absl::StrCat(path.string(), ": ", StatusDetail(map.status())));
  }
  map->report.source_sha256 = Sha256Hex(bytes);
  return map;
}

absl::StatusOr<std::shared_ptr<const MapRegion>> LoadLanelet2Region(
    const std::filesystem::path& file, std::string_view name, const geo::CityFrameParams& frame,
    const Lanelet2Options& options, int64_t version) {
  const absl::Time start = absl::Now();
  HIVT_ASSIGN_OR_RETURN(Lanelet2Map map, LoadLanelet2File(file, frame, options));
  auto region = std::make_shared<MapRegion>();
  region->name = std::string(name);
  region->frame = frame;
  region->area = std::move(map.area);
  region->source_path = file;
  region->source_sha256 = map.report.source_sha256;
  region->version = version;
  region->resident_bytes = static_cast<int64_t>(map.lanes.index.ApproximateBytes());
  region->index = std::move(map.lanes.index);
  region->load_seconds = absl::ToDoubleSeconds(absl::Now() - start);
  return region;
}

absl::StatusOr<geo::CityFrameParams> Lanelet2OwnFrame(absl::string_view osm_xml) {
  HIVT_RETURN_IF_ERROR(CheckXmlShape(osm_xml, Lanelet2Options()));
  HIVT_ASSIGN_OR_RETURN(const RawMap raw, ReadRawMap(osm_xml));
  return OwnFrameOf(raw);
}

absl::StatusOr<Lanelet2Map> ParseLanelet2MapInOwnFrame(absl::string_view osm_xml,
                                                       const Lanelet2Options& options) {
  HIVT_RETURN_IF_ERROR(options.Validate());
  HIVT_RETURN_IF_ERROR(CheckXmlShape(osm_xml, options));
  HIVT_ASSIGN_OR_RETURN(RawMap raw, ReadRawMap(osm_xml));
  HIVT_ASSIGN_OR_RETURN(const geo::CityFrameParams frame, OwnFrameOf(raw));
  return BuildFromRaw(osm_xml, std::move(raw), frame, options);
}

absl::string_view IntersectionRuleName(IntersectionRule rule) {
  switch (rule) {
    case IntersectionRule::kNone:
      return "none";
    case IntersectionRule::kTurnDirection:
      return "turn_direction";
    case IntersectionRule::kTrafficLight:
      return "traffic_light";
    case IntersectionRule::kRightOfWay:
      return "right_of_way";
    case IntersectionRule::kCrossing:
      return "crossing";
    case IntersectionRule::kMerge:
      return "merge";
  }
  return "none";
}

}  // namespace hivt::map

#include "map/osm_region.h"

#include <cmath>
#include <optional>
#include <utility>
#include <vector>

#include <absl/strings/str_cat.h>
#include <absl/time/clock.h>

#include "common/status_macros.h"
#include "geo/city_frame.h"

namespace hivt::map {

absl::Status OsmRegionOptions::Validate() const {
  HIVT_RETURN_IF_ERROR(lanes.Validate());
  return index.Validate();
}

absl::StatusOr<OsmLanes> LoadOsmLanesInCity(const std::filesystem::path& file,
                                            std::string_view city_code_or_name,
                                            const OsmLaneOptions& options) {
  HIVT_ASSIGN_OR_RETURN(std::unique_ptr<geo::CityFrame> frame,
                        geo::CityFrame::Create(city_code_or_name));
  return LoadOsmLanes(file, *frame, options);
}

namespace {

// The road nodes of `network` (present ones), for the hull and the meridian check.
std::vector<geo::LonLat> RoadNodes(const OsmRoadNetwork& network) {
  std::vector<geo::LonLat> nodes;
  nodes.reserve(network.way_nodes.size());
  for (const OsmWayNode& node : network.way_nodes) {
    if (node.present()) nodes.push_back({node.lon_deg, node.lat_deg});
  }
  return nodes;
}

absl::Status CheckNearCentralMeridian(absl::Span<const geo::LonLat> nodes,
                                      const geo::CityFrameParams& frame) {
  const double central_lon = -183.0 + 6.0 * frame.utm_zone;
  // Along a parallel, a degree of longitude is at most 111.32 km * cos(lat); this bounds the
  // easting offset from above by a hair (the projection stretches it by up to 0.04 %), enough
  // to tell 440 km from a region that needs its own zone.
  for (const geo::LonLat& node : nodes) {
    const double offset_m = std::abs(node.lon_deg - central_lon) * 111'320.0 *
                            std::cos(node.lat_deg * 3.14159265358979323846 / 180.0);
    if (offset_m > kMaxDistanceFromCentralMeridianM) {
      return absl::InvalidArgumentError(absl::StrCat(
          "road node at lon ", node.lon_deg, ", lat ", node.lat_deg, " lies about ",
          static_cast<int64_t>(offset_m / 1000.0), " km from the central meridian of UTM zone ",
          frame.utm_zone, " (at most ", kMaxDistanceFromCentralMeridianM / 1000.0,
          " km keeps the scale error under 0.2 %): split the region or give it another zone"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::shared_ptr<const MapRegion>> LoadOsmRegion(const std::filesystem::path& file,
                                                               std::string_view name,
                                                               const geo::CityFrameParams& frame,
                                                               const OsmRegionOptions& options,
                                                               int64_t version) {
  const absl::Time start = absl::Now();
  auto region = std::make_shared<MapRegion>();
  region->name = std::string(name);
  region->frame = frame;
  region->source_path = file;
  region->version = version;
  {
    HIVT_ASSIGN_OR_RETURN(std::optional<LonLatBox> bounds, ReadOsmFileBounds(file));
    HIVT_ASSIGN_OR_RETURN(OsmRoadNetwork network, ReadOsmRoadNetwork(file));
    const std::vector<geo::LonLat> nodes = RoadNodes(network);
    HIVT_RETURN_IF_ERROR(CheckNearCentralMeridian(nodes, frame));
    if (bounds) {
      region->area = AreaOfBox(*bounds);
    } else if (absl::StatusOr<RegionArea> hull = ConvexHullArea(nodes); hull.ok()) {
      region->area = *std::move(hull);
    } else if (!nodes.empty()) {
      // Roads along one line (or at one point) span no polygon: their box still says where they
      // are. A file without road nodes has no area and is never found by position.
      region->area = AreaOfBox(BoxOfPoints(nodes));
    }
    HIVT_ASSIGN_OR_RETURN(std::unique_ptr<geo::CityFrame> city_frame,
                          geo::CityFrame::Create(frame));
    HIVT_ASSIGN_OR_RETURN(OsmLanes lanes, BuildOsmLanes(network, *city_frame, options.lanes));
    HIVT_ASSIGN_OR_RETURN(region->index, LaneIndex::Build(lanes.polylines, options.index));
    region->source_sha256 = lanes.report.source_sha256;
    region->report = std::move(lanes.report);
  }
  region->resident_bytes = static_cast<int64_t>(
      sizeof(MapRegion) + region->name.capacity() + region->source_sha256.capacity() +
      region->source_path.native().capacity() + region->report.file.capacity() +
      region->report.source_sha256.capacity() +
      region->area.polygon.capacity() * sizeof(geo::LonLat) + region->index.ApproximateBytes() -
      sizeof(LaneIndex));
  region->load_seconds = absl::ToDoubleSeconds(absl::Now() - start);
  return std::shared_ptr<const MapRegion>(std::move(region));
}

absl::StatusOr<std::shared_ptr<const MapRegion>> OpenTiledRegion(
    const std::filesystem::path& dir, std::string_view name, const geo::CityFrameParams& frame,
    const TiledLaneStoreOptions& store_options, int64_t version) {
  const absl::Time start = absl::Now();
  HIVT_ASSIGN_OR_RETURN(std::unique_ptr<TiledLaneStore> store,
                        TiledLaneStore::Open(dir, store_options));
  const TiledLaneStoreInfo& info = store->Info();
  // The frames agree to well under a millimetre or not at all (both come from the same origin).
  constexpr double kSameOriginM = 1e-6;
  if (info.frame.utm_zone != frame.utm_zone ||
      std::abs(info.frame.origin_easting_m - frame.origin_easting_m) > kSameOriginM ||
      std::abs(info.frame.origin_northing_m - frame.origin_northing_m) > kSameOriginM) {
    return absl::InvalidArgumentError(absl::StrCat(
        info.file.string(), ": built in UTM zone ", info.frame.utm_zone, " with origin ",
        info.frame.origin_lat_deg, ", ", info.frame.origin_lon_deg,
        ", not in the region's frame (zone ", frame.utm_zone, ", origin ", frame.origin_lat_deg,
        ", ", frame.origin_lon_deg, "): rebuild it with that frame"));
  }
  auto region = std::make_shared<MapRegion>();
  region->name = std::string(name);
  region->frame = frame;
  region->area = info.area;
  region->source_path = dir;
  region->source_sha256 = info.source_sha256;
  region->version = version;
  region->report.file = info.source_file;
  region->report.source_sha256 = info.source_sha256;
  region->report.num_kept_nodes = info.num_kept_nodes;
  region->report.num_markers = info.num_markers;
  region->report.num_polylines = info.num_polylines;
  region->report.num_segments = info.num_segments;
  region->report.num_intersection_segments = info.num_intersection_segments;
  region->store = std::move(store);
  region->resident_bytes = static_cast<int64_t>(
      sizeof(MapRegion) + region->name.capacity() + region->source_sha256.capacity() +
      region->source_path.native().capacity() +
      region->area.polygon.capacity() * sizeof(geo::LonLat) +
      static_cast<size_t>(info.tiles_total) * 32);  // the tile directory, about
  region->load_seconds = absl::ToDoubleSeconds(absl::Now() - start);
  return std::shared_ptr<const MapRegion>(std::move(region));
}

}  // namespace hivt::map

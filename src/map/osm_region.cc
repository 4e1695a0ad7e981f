#include "map/osm_region.h"

#include <utility>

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

absl::StatusOr<std::shared_ptr<const OsmRegion>> LoadOsmRegion(const std::filesystem::path& file,
                                                               std::string_view city_code,
                                                               const OsmRegionOptions& options,
                                                               int64_t version) {
  const absl::Time start = absl::Now();
  auto region = std::make_shared<OsmRegion>();
  region->city_code = std::string(city_code);
  region->source_path = file;
  region->version = version;
  {
    HIVT_ASSIGN_OR_RETURN(OsmLanes lanes, LoadOsmLanesInCity(file, city_code, options.lanes));
    HIVT_ASSIGN_OR_RETURN(region->index, LaneIndex::Build(lanes.polylines, options.index));
    region->source_sha256 = lanes.report.source_sha256;
    region->report = std::move(lanes.report);
  }
  region->resident_bytes = static_cast<int64_t>(
      sizeof(OsmRegion) + region->city_code.capacity() + region->source_sha256.capacity() +
      region->source_path.native().capacity() + region->report.file.capacity() +
      region->report.source_sha256.capacity() + region->index.ApproximateBytes() -
      sizeof(LaneIndex));
  region->load_seconds = absl::ToDoubleSeconds(absl::Now() - start);
  return std::shared_ptr<const OsmRegion>(std::move(region));
}

}  // namespace hivt::map

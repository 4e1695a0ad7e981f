// HD map loading: an Argoverse 2 log map archive (JSON) -> lane segments with their boundaries and
// topology, the 10-point centerlines of docs/spec/preprocessing.md 7.1 as LanePolylines, and a
// LaneIndex.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <absl/status/status.h>
#include <absl/status/statusor.h>
#include <absl/strings/string_view.h>
#include <absl/types/span.h>

#include "map/lane_index.h"
#include "map/lane_polyline.h"

namespace hivt::map {

struct Point3 {
  double x_m = 0.0;  // city frame
  double y_m = 0.0;
  double z_m = 0.0;
};

// AV2 `lane_type`. Every type enters the model (docs/spec/preprocessing.md 7.1); kOther keeps a map
// with a newer type usable.
enum class LaneType { kVehicle, kBike, kBus, kOther };

// One entry of the archive's `lane_segments`, as given (boundaries unresampled).
struct HdLaneSegment {
  int64_t id = 0;
  LaneType lane_type = LaneType::kOther;
  bool is_intersection = false;
  std::vector<Point3> left_boundary_city_m;
  std::vector<Point3> right_boundary_city_m;
  std::vector<int64_t> successors;
  std::vector<int64_t> predecessors;
  std::optional<int64_t> left_neighbor_id;
  std::optional<int64_t> right_neighbor_id;
};

// |x|, |y| and |z| of a map point (city frame, metres): an AV2 city frame spans tens of kilometres.
inline constexpr double kMaxMapCoordinateM = 1e6;

struct HdMapOptions {
  int centerline_points =
      10;  // docs/spec/preprocessing.md 1 `centerline_points`; what the model was trained on
  LaneIndexOptions index;
  // Checked before the JSON is parsed: an AV2 archive nests 5 levels and weighs ~0.1-1 MB, while
  // its parsed form costs many times its text. Inline maps are bounded by the message size too.
  int max_json_depth = 64;
  size_t max_json_bytes = size_t{32} << 20;
  absl::Status Validate() const;
};

// A parsed HD map. Plain immutable data once built: share it as std::shared_ptr<const HdMap>.
struct HdMap {
  std::vector<HdLaneSegment> lane_segments;  // by id ascending
  std::vector<LanePolyline> centerlines;     // one per lane segment, same order and ids
  LaneIndex index;                           // over the centerlines' segments

  // Heap bytes held, for the map store's budget.
  size_t ApproximateBytes() const;
};

// Parses an AV2 log map archive held in memory (maps arrive inline in requests). Drivable areas and
// pedestrian crossings are not read: HiVT has no input for them. Fails with INVALID_ARGUMENT
// (reason invalid_map) naming the JSON path of the first bad field: text over
// options.max_json_bytes or nested deeper than options.max_json_depth (both before parsing), a
// coordinate that is not finite or beyond kMaxMapCoordinateM. Echoed input is cut at 512 bytes.
absl::StatusOr<HdMap> ParseHdMapJson(absl::string_view json, const HdMapOptions& options = {});

// Reads and parses a log_map_archive_*.json file; NOT_FOUND when it cannot be read, otherwise as
// ParseHdMapJson with the file's path in the message.
absl::StatusOr<HdMap> LoadHdMapFile(const std::filesystem::path& path,
                                    const HdMapOptions& options = {});

// docs/spec/preprocessing.md 7.1 step 1-2: drops exact consecutive repeats, then resamples to
// `num_points` points equally spaced in 3D arc length (K copies of a single distinct point).
// Requires a non-empty boundary and num_points >= 2.
std::vector<Point3> ResampleBoundary(absl::Span<const Point3> boundary, int num_points);

// docs/spec/preprocessing.md 7.1: the mean of both resampled boundaries, x and y.
std::vector<Point2> LaneCenterline(absl::Span<const Point3> left_boundary,
                                   absl::Span<const Point3> right_boundary, int num_points);

}  // namespace hivt::map

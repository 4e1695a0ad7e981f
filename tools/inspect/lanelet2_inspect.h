// hivt-inspect lanelet2: a Lanelet2 map as the server reads it (map/lanelet2_map.h). Writes
// lanelets.csv (every lanelet relation: subtype, kept or dropped, why it is an intersection lane),
// lane_features.csv (the lanes in the lanes.csv format of fixtures/preprocess/README.md, whose
// polyline_id is the lanelet id, or its opposite_lane_id for the opposite direction of a two-way
// lanelet) and map.svg
// (bounds, centrelines, directions, intersections, crosswalks), alone in the map's own frame or
// for a scene in its city frame.
#pragma once

#include <filesystem>

#include <absl/status/statusor.h>

#include "inspect/reference_writer.h"

namespace hivt::inspect {

struct Lanelet2InspectOptions {
  std::filesystem::path map_file;
  // Empty: the whole map in its own frame (map::Lanelet2OwnFrame), every segment in
  // lane_features.csv. Otherwise the scene's city frame, and the lane features the model reads
  // for that scene (preprocessed as `preprocess --map-source lanelet2` does).
  std::filesystem::path scenario_file;
  double map_radius_m = 100.0;  // docs/spec/preprocessing.md 7.4, with a scene
  int width_px = 1100;          // of map.svg
  double margin_m = 15.0;       // around the drawing
};

// Reads the map (and the scene), writes the three files into `out_dir` (created if needed). Errors
// name the file: NOT_FOUND for a map that cannot be read, the parser's INVALID_ARGUMENT for one
// that does not parse.
absl::StatusOr<WriteSummary> InspectLanelet2(const Lanelet2InspectOptions& options,
                                             const std::filesystem::path& out_dir);

}  // namespace hivt::inspect

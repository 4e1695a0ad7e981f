// Writers for the reference formats: fixtures/preprocess/README.md (agents.csv, agent_steps.csv,
// future.csv, lanes.csv, aa_steps.csv, meta.json) from an EncodedScene, and fixtures/osm/README.md
// (lanes_<name>.csv, markers_<name>.csv) from OsmLanes. Every number comes from the library's
// outputs; the counts of docs/spec/preprocessing.md 6.2 (a model-side filter) are read off the
// EncodedScene tensors.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <absl/status/status.h>
#include <absl/status/statusor.h>
#include <absl/strings/string_view.h>
#include <absl/types/span.h>

#include "inspect/scene_source.h"
#include "map/lane_index.h"
#include "map/lane_polyline.h"
#include "map/osm_lanes.h"
#include "scene/preprocess.h"

namespace hivt::inspect {

// Creates `dir` and its parents for output files; PERMISSION_DENIED naming it when that fails.
absl::Status MakeOutputDir(const std::filesystem::path& dir);
// Writes `text` to `file` in one go; an error names the file.
absl::Status WriteTextFile(const std::filesystem::path& file, absl::string_view text);

// Pairs whose distance is within this of a radius are listed in meta.json (fixture README).
inline constexpr double kNearThresholdM = 1e-3;

// Spec 6.2 applied to the scene's float32 positions, as the model applies it.
struct AgentAgentSteps {
  struct Step {
    int64_t valid_agents = 0;
    int64_t valid_pairs = 0;         // ordered pairs with both ends valid
    int64_t edges = 0;               // of those, strictly closer than local_radius
    std::vector<int64_t> in_degree;  // [N] surviving edges per target node
  };
  std::vector<Step> steps;  // [50]
  // Per target node i: N characters, character j is '1' when edge j -> i survives at step 49.
  std::vector<std::string> sources_now;
  // [t, source, target, distance] within kNearThresholdM of local_radius.
  std::vector<std::vector<double>> near_threshold;
};
AgentAgentSteps CountAgentAgentEdges(const scene::EncodedScene& encoded, double local_radius_m);

// One row of lanes.csv (fixtures/preprocess/README.md): a lane segment as the model reads it.
struct LaneFeatureRow {
  // Its lane: HD lane segment, OSM way, Lanelet2 lanelet (or the opposite_lane_id of a two-way
  // one, lanelets.csv).
  int64_t polyline_id = 0;
  int segment_index = 0;
  map::Point2 position;  // start; in the scene frame for a scene, the city frame for a whole map
  map::Point2 vector;    // end minus start, in the same frame
  int64_t is_intersection = 0;
  int64_t turn_direction = 0;
  int64_t traffic_control = 0;
  int64_t num_agent_edges = 0;  // lane-actor pairs of this segment
  std::string agents;           // one character per node: '1' where it pairs with this segment
};

// The lane features of a preprocessed scene, in lane order.
std::vector<LaneFeatureRow> SceneLaneFeatures(const scene::EncodedScene& encoded);
// Every segment of a map in preprocessing order, in its city frame, without agents (no pairs).
std::vector<LaneFeatureRow> MapLaneFeatures(const map::LaneIndex& lanes);
// Writes `rows` as lanes.csv to `file`.
absl::Status WriteLaneFeaturesCsv(absl::Span<const LaneFeatureRow> rows,
                                  const std::filesystem::path& file);

struct PreprocessWriteOptions {
  double local_radius_m =
      50.0;  // the served model's agent-agent radius (docs/spec/preprocessing.md 1, 6.2)
};

// What was written, for the summary on stdout.
struct WriteSummary {
  std::vector<std::filesystem::path> files;
  std::vector<std::string> facts;  // "25 nodes", "639 lane segments", ...
};

// Writes the six files of fixtures/preprocess/README.md into `out_dir` (created if needed).
absl::StatusOr<WriteSummary> WritePreprocessReference(const LoadedScene& scene,
                                                      const std::filesystem::path& out_dir,
                                                      const PreprocessWriteOptions& options = {});

struct OsmWriteOptions {
  std::string name = "osm";  // file suffix: lanes_<name>.csv, markers_<name>.csv
  double radius_m = 125.0;   // segments whose start is strictly closer to an agent now
};

// Writes lanes_<name>.csv and markers_<name>.csv of fixtures/osm/README.md. `agents_now` are the
// city-frame positions of the agents observed now. An empty selection is an error naming
// `osm_file`: the file does not cover the scene.
absl::StatusOr<WriteSummary> WriteOsmReference(const map::OsmLanes& lanes,
                                               absl::Span<const map::Point2> agents_now,
                                               const std::filesystem::path& osm_file,
                                               const std::filesystem::path& out_dir,
                                               const OsmWriteOptions& options = {});

}  // namespace hivt::inspect

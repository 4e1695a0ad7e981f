#include "inspect/reference_writer.h"

#include <cmath>
#include <fstream>
#include <map>
#include <system_error>
#include <utility>

#include <ATen/ATen.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>
#include <absl/strings/str_join.h>
#include <nlohmann/json.hpp>

#include "map/lane_index.h"
#include "map/region_cache.h"
#include "model/step_graph.h"
#include "scene/scene_input.h"

namespace hivt::inspect {
namespace {

constexpr int kH = scene::kHistorySteps;
constexpr int kF = scene::kFutureSteps;

// A file written in one go; Close() reports a failed write with the file's name.
class OutputFile {
 public:
  explicit OutputFile(std::filesystem::path path) : path_(std::move(path)), out_(path_) {}
  std::ofstream& stream() { return out_; }
  absl::Status Close() {
    out_.close();
    if (!out_) return absl::InternalError(absl::StrCat(path_.string(), ": write failed"));
    return absl::OkStatus();
  }
  bool opened() const { return out_.is_open(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  std::ofstream out_;
};

absl::StatusOr<std::unique_ptr<OutputFile>> Open(const std::filesystem::path& path) {
  auto file = std::make_unique<OutputFile>(path);
  if (!file->opened()) {
    return absl::PermissionDeniedError(absl::StrCat(path.string(), ": cannot write"));
  }
  return file;
}

std::string M6(double value) { return absl::StrFormat("%.6f", value); }
std::string M4(double value) { return absl::StrFormat("%.4f", value); }
std::string R9(double value) { return absl::StrFormat("%.9f", value); }

// Read-only views of the EncodedScene tensors, as double / bool / int64 vectors.
std::vector<double> Doubles(const at::Tensor& tensor) {
  const at::Tensor t = tensor.to(at::kDouble).contiguous();
  return std::vector<double>(t.data_ptr<double>(), t.data_ptr<double>() + t.numel());
}
std::vector<int64_t> Longs(const at::Tensor& tensor) {
  const at::Tensor t = tensor.to(at::kLong).contiguous();
  return std::vector<int64_t>(t.data_ptr<int64_t>(), t.data_ptr<int64_t>() + t.numel());
}

// The lane-actor pairs as (lane, node) rows plus their vectors.
struct LaneActorPairs {
  std::vector<int64_t> lane;
  std::vector<int64_t> node;
  std::vector<double> vector;  // [E, 2]
};
LaneActorPairs PairsOf(const scene::EncodedScene& encoded) {
  LaneActorPairs pairs;
  const std::vector<int64_t> index = Longs(encoded.input.lane_actor_index);
  const size_t count = index.size() / 2;
  pairs.lane.assign(index.begin(), index.begin() + static_cast<std::ptrdiff_t>(count));
  pairs.node.assign(index.begin() + static_cast<std::ptrdiff_t>(count), index.end());
  pairs.vector = Doubles(encoded.input.lane_actor_vectors);
  return pairs;
}

double Sum(const std::vector<double>& values) {
  double sum = 0.0;
  for (double v : values) sum += v;
  return sum;
}

}  // namespace

absl::Status MakeOutputDir(const std::filesystem::path& dir) {
  std::error_code error;
  std::filesystem::create_directories(dir, error);
  if (error || !std::filesystem::is_directory(dir)) {
    return absl::PermissionDeniedError(
        absl::StrCat(dir.string(), ": cannot create the output directory: ", error.message()));
  }
  return absl::OkStatus();
}

absl::Status WriteTextFile(const std::filesystem::path& file, absl::string_view text) {
  absl::StatusOr<std::unique_ptr<OutputFile>> output = Open(file);
  if (!output.ok()) return output.status();
  (*output)->stream() << text;
  return (*output)->Close();
}

AgentAgentSteps CountAgentAgentEdges(const scene::EncodedScene& encoded, double local_radius_m) {
  const int64_t n = encoded.num_nodes;
  const std::vector<double> positions = Doubles(encoded.input.positions);  // [N, 50, 2]
  const at::Tensor padding = encoded.input.padding_mask.contiguous();
  const bool* padded = padding.data_ptr<bool>();  // [N, 110]
  auto valid = [&](int64_t i, int t) { return !padded[i * (kH + kF) + t]; };
  AgentAgentSteps result;
  result.steps.resize(kH);
  result.sources_now.assign(static_cast<size_t>(n), std::string(static_cast<size_t>(n), '0'));
  // The edges are the model's own (docs/spec/preprocessing.md 6.2); the pair loop only counts
  // candidates and lists the pairs whose distance is too close to the radius for an exact
  // comparison.
  const model::StepGraph graph = model::BuildStepGraph(encoded.input, kH, local_radius_m, {0, n});
  const std::vector<int64_t> edge_index = Longs(graph.edge_index);  // [2, E']
  const size_t num_edges = edge_index.size() / 2;
  int64_t edge = 0;
  for (int t = 0; t < kH; ++t) {
    AgentAgentSteps::Step& step = result.steps[t];
    step.in_degree.assign(static_cast<size_t>(n), 0);
    for (; edge < graph.step_ends[t]; ++edge) {
      const int64_t source = edge_index[edge];
      const int64_t target = edge_index[num_edges + edge];
      ++step.edges;
      ++step.in_degree[target];
      if (t == scene::kNowStep) result.sources_now[target][source] = '1';
    }
    for (int64_t j = 0; j < n; ++j) {
      if (!valid(j, t)) continue;
      ++step.valid_agents;
      for (int64_t i = 0; i < n; ++i) {
        if (i == j || !valid(i, t)) continue;
        ++step.valid_pairs;
        // The offset source minus target, as the model builds it from the float32 positions.
        const float dx = static_cast<float>(positions[(j * kH + t) * 2]) -
                         static_cast<float>(positions[(i * kH + t) * 2]);
        const float dy = static_cast<float>(positions[(j * kH + t) * 2 + 1]) -
                         static_cast<float>(positions[(i * kH + t) * 2 + 1]);
        const double distance = std::hypot(static_cast<double>(dx), static_cast<double>(dy));
        if (std::abs(distance - local_radius_m) <= kNearThresholdM) {
          result.near_threshold.push_back(
              {static_cast<double>(t), static_cast<double>(j), static_cast<double>(i), distance});
        }
      }
    }
  }
  return result;
}

std::vector<LaneFeatureRow> SceneLaneFeatures(const scene::EncodedScene& encoded) {
  const std::vector<double> positions = Doubles(encoded.lane_positions);
  const std::vector<double> vectors = Doubles(encoded.input.lane_vectors);
  const std::vector<int64_t> is_intersection = Longs(encoded.input.is_intersections);
  const std::vector<int64_t> turn_direction = Longs(encoded.input.turn_directions);
  const std::vector<int64_t> traffic_control = Longs(encoded.input.traffic_controls);
  std::vector<LaneFeatureRow> rows(encoded.lane_segments.size());
  for (size_t l = 0; l < rows.size(); ++l) {
    LaneFeatureRow& row = rows[l];
    row.polyline_id = encoded.lane_segments[l].polyline_id;
    row.segment_index = encoded.lane_segments[l].segment_index;
    row.position = map::Point2{positions[2 * l], positions[2 * l + 1]};
    row.vector = map::Point2{vectors[2 * l], vectors[2 * l + 1]};
    row.is_intersection = is_intersection[l];
    row.turn_direction = turn_direction[l];
    row.traffic_control = traffic_control[l];
    row.agents.assign(static_cast<size_t>(encoded.num_nodes), '0');
  }
  const LaneActorPairs pairs = PairsOf(encoded);
  for (size_t e = 0; e < pairs.lane.size(); ++e) {
    LaneFeatureRow& row = rows[pairs.lane[e]];
    ++row.num_agent_edges;
    row.agents[pairs.node[e]] = '1';
  }
  return rows;
}

std::vector<LaneFeatureRow> MapLaneFeatures(const map::LaneIndex& lanes) {
  std::vector<LaneFeatureRow> rows;
  for (const map::LaneSegment& segment : lanes.AllSegments()) {
    LaneFeatureRow& row = rows.emplace_back();
    row.polyline_id = segment.polyline_id;
    row.segment_index = segment.segment_index;
    row.position = segment.start_city_m;
    row.vector = map::Point2{segment.end_city_m.x_m - segment.start_city_m.x_m,
                             segment.end_city_m.y_m - segment.start_city_m.y_m};
    row.is_intersection = segment.is_intersection;
  }
  return rows;
}

absl::Status WriteLaneFeaturesCsv(absl::Span<const LaneFeatureRow> rows,
                                  const std::filesystem::path& file) {
  absl::StatusOr<std::unique_ptr<OutputFile>> output = Open(file);
  if (!output.ok()) return output.status();
  std::ofstream& out = (*output)->stream();
  out << "lane,polyline_id,segment,pos_x,pos_y,vec_x,vec_y,is_intersection,turn_direction,"
         "traffic_control,num_agent_edges,agents\n";
  for (size_t l = 0; l < rows.size(); ++l) {
    const LaneFeatureRow& row = rows[l];
    out << absl::StrCat(l, ",", row.polyline_id, ",", row.segment_index, ",", M6(row.position.x_m),
                        ",", M6(row.position.y_m), ",", M6(row.vector.x_m), ",", M6(row.vector.y_m),
                        ",", row.is_intersection, ",", row.turn_direction, ",", row.traffic_control,
                        ",", row.num_agent_edges, ",", row.agents, "\n");
  }
  return (*output)->Close();
}

absl::StatusOr<WriteSummary> WritePreprocessReference(const LoadedScene& scene,
                                                      const std::filesystem::path& out_dir,
                                                      const PreprocessWriteOptions& options) {
  if (absl::Status status = MakeOutputDir(out_dir); !status.ok()) return status;
  const scene::EncodedScene& encoded = scene.encoded;
  const scene::SceneMeta& meta = encoded.meta;
  const int64_t n = encoded.num_nodes;
  const int64_t num_lanes = encoded.lane_positions.size(0);
  const std::vector<double> positions = Doubles(encoded.input.positions);  // [N, 50, 2]
  const std::vector<double> x = Doubles(encoded.input.x);                  // [N, 50, 2]
  const std::vector<double> y = Doubles(encoded.input.y);                  // [N, 60, 2]
  const at::Tensor padding_tensor = encoded.input.padding_mask.contiguous();
  const at::Tensor bos_tensor = encoded.input.bos_mask.contiguous();
  const bool* padded = padding_tensor.data_ptr<bool>();
  const bool* bos = bos_tensor.data_ptr<bool>();
  const std::vector<int64_t> agent_type = Longs(encoded.input.agent_type);
  const std::vector<int64_t> category = Longs(encoded.agent_category);
  const std::vector<int64_t> predict = Longs(encoded.predict_mask);
  const std::vector<double> lane_positions = Doubles(encoded.lane_positions);
  const std::vector<double> lane_vectors = Doubles(encoded.input.lane_vectors);
  const LaneActorPairs pairs = PairsOf(encoded);
  const AgentAgentSteps aa = CountAgentAgentEdges(encoded, options.local_radius_m);

  // Per node views of the lane-actor pairs (the per lane ones are in lanes.csv).
  std::vector<int64_t> node_edges(static_cast<size_t>(n), 0);
  std::vector<double> node_sum_x(static_cast<size_t>(n), 0.0);
  std::vector<double> node_sum_y(static_cast<size_t>(n), 0.0);
  for (size_t e = 0; e < pairs.lane.size(); ++e) {
    const int64_t a = pairs.node[e];
    ++node_edges[a];
    node_sum_x[a] += pairs.vector[2 * e];
    node_sum_y[a] += pairs.vector[2 * e + 1];
  }
  // Lane-actor decisions within kNearThresholdM of map_radius, from the float32 tensors.
  nlohmann::json near_lane_actor = nlohmann::json::array();
  for (int64_t l = 0; l < num_lanes; ++l) {
    for (int64_t a = 0; a < n; ++a) {
      const double dx = lane_positions[2 * l] - positions[(a * kH + scene::kNowStep) * 2];
      const double dy = lane_positions[2 * l + 1] - positions[(a * kH + scene::kNowStep) * 2 + 1];
      const double distance = std::hypot(dx, dy);
      if (std::abs(distance - scene.options.map_radius_m) <= kNearThresholdM) {
        near_lane_actor.push_back({l, a, distance});
      }
    }
  }

  WriteSummary summary;
  auto finish = [&](std::unique_ptr<OutputFile> file) -> absl::Status {
    summary.files.push_back(file->path());
    return file->Close();
  };

  {  // agents.csv
    absl::StatusOr<std::unique_ptr<OutputFile>> file = Open(out_dir / "agents.csv");
    if (!file.ok()) return file.status();
    std::ofstream& out = (*file)->stream();
    out << "node,track_id,object_type,type_index,category,is_reference,is_av,num_valid_history,"
           "predict,heading_source,rotate_angle,heading_city,current_city_x,current_city_y,"
           "current_x,current_y,num_target_steps,lane_edges,lane_edge_sum_x,lane_edge_sum_y,"
           "aa_sources_t49\n";
    for (int64_t i = 0; i < n; ++i) {
      const scene::SceneNode& node = meta.nodes[i];
      int targets = 0;
      for (int k = 0; k < kF; ++k) targets += padded[i * (kH + kF) + kH + k] ? 0 : 1;
      out << absl::StrCat(
          i, ",", node.track_id, ",", std::string(scene::ObjectTypeName(node.object_type)), ",",
          agent_type[i], ",", category[i], ",", i == encoded.agent_index ? 1 : 0, ",",
          i == encoded.av_index ? 1 : 0, ",", node.num_valid_history, ",", predict[i], ",",
          static_cast<int>(node.heading_source), ",", R9(node.rotate_angle_rad), ",",
          R9(node.heading_city_rad), ",", M6(node.x_city_m), ",", M6(node.y_city_m), ",",
          M6(positions[(i * kH + scene::kNowStep) * 2]), ",",
          M6(positions[(i * kH + scene::kNowStep) * 2 + 1]), ",", targets, ",", node_edges[i], ",",
          M4(node_sum_x[i]), ",", M4(node_sum_y[i]), ",", aa.sources_now[i], "\n");
    }
    if (absl::Status status = finish(*std::move(file)); !status.ok()) return status;
  }
  {  // agent_steps.csv
    absl::StatusOr<std::unique_ptr<OutputFile>> file = Open(out_dir / "agent_steps.csv");
    if (!file.ok()) return file.status();
    std::ofstream& out = (*file)->stream();
    out << "node,t,bos,pos_x,pos_y,dx,dy\n";
    for (int64_t i = 0; i < n; ++i) {
      for (int t = 0; t < kH; ++t) {
        if (padded[i * (kH + kF) + t]) continue;
        const int64_t s = (i * kH + t) * 2;
        out << absl::StrCat(i, ",", t, ",", bos[i * kH + t] ? 1 : 0, ",", M6(positions[s]), ",",
                            M6(positions[s + 1]), ",", M6(x[s]), ",", M6(x[s + 1]), "\n");
      }
    }
    if (absl::Status status = finish(*std::move(file)); !status.ok()) return status;
  }
  {  // future.csv
    absl::StatusOr<std::unique_ptr<OutputFile>> file = Open(out_dir / "future.csv");
    if (!file.ok()) return file.status();
    std::ofstream& out = (*file)->stream();
    out << "node,k,y_x,y_y\n";
    for (int64_t i = 0; i < n; ++i) {
      for (int k = 0; k < kF; ++k) {
        if (padded[i * (kH + kF) + kH + k]) continue;
        const int64_t s = (i * kF + k) * 2;
        out << absl::StrCat(i, ",", k, ",", M6(y[s]), ",", M6(y[s + 1]), "\n");
      }
    }
    if (absl::Status status = finish(*std::move(file)); !status.ok()) return status;
  }
  {
    const std::filesystem::path lanes_file = out_dir / "lanes.csv";
    summary.files.push_back(lanes_file);
    if (absl::Status status = WriteLaneFeaturesCsv(SceneLaneFeatures(encoded), lanes_file);
        !status.ok()) {
      return status;
    }
  }
  {  // aa_steps.csv
    absl::StatusOr<std::unique_ptr<OutputFile>> file = Open(out_dir / "aa_steps.csv");
    if (!file.ok()) return file.status();
    std::ofstream& out = (*file)->stream();
    out << "t,valid_agents,valid_pairs,edges,in_degree\n";
    for (int t = 0; t < kH; ++t) {
      const AgentAgentSteps::Step& step = aa.steps[t];
      out << absl::StrCat(t, ",", step.valid_agents, ",", step.valid_pairs, ",", step.edges, ",",
                          absl::StrJoin(step.in_degree, " "), "\n");
    }
    if (absl::Status status = finish(*std::move(file)); !status.ok()) return status;
  }

  int64_t num_predicted = 0;
  for (int64_t p : predict) num_predicted += p;
  const std::vector<double> lane_actor_vectors = pairs.vector;
  double sum_lane_actor_x = 0.0, sum_lane_actor_y = 0.0;
  for (size_t e = 0; e < pairs.lane.size(); ++e) {
    sum_lane_actor_x += lane_actor_vectors[2 * e];
    sum_lane_actor_y += lane_actor_vectors[2 * e + 1];
  }
  double sum_abs_x = 0.0;
  for (double v : x) sum_abs_x += std::abs(v);
  int64_t sum_history_valid = 0, sum_future_targets = 0, sum_bos = 0;
  for (int64_t i = 0; i < n; ++i) {
    for (int t = 0; t < kH; ++t) sum_history_valid += padded[i * (kH + kF) + t] ? 0 : 1;
    for (int k = 0; k < kF; ++k) sum_future_targets += padded[i * (kH + kF) + kH + k] ? 0 : 1;
    for (int t = 0; t < kH; ++t) sum_bos += bos[i * kH + t] ? 1 : 0;
  }
  const scene::SceneInput& input = scene.scenario.scene;
  const SceneSourceOptions& source = scene.options;

  nlohmann::json meta_json;
  meta_json["spec_version"] = "1.0";
  meta_json["scene_id"] = scene.scenario.scenario_id;
  meta_json["city"] = input.city ? std::string(scene::CityName(*input.city)) : input.region;
  meta_json["source"] = {{"scenario", source.scenario_file.string()},
                         {"map", source.map_source == scene::MapSource::kHd
                                     ? nlohmann::json(source.hd_map_file.string())
                                 : source.map_source == scene::MapSource::kOsm
                                     ? nlohmann::json(source.osm_file.string())
                                 : source.map_source == scene::MapSource::kLanelet2
                                     ? nlohmann::json(source.lanelet2_file.string())
                                     : nlohmann::json(nullptr)},
                         {"map_source", std::string(scene::MapSourceName(source.map_source))},
                         {"written_by", "hivt-inspect preprocess"}};
  meta_json["config"] = {{"history_steps", kH},
                         {"future_steps", kF},
                         {"local_radius", options.local_radius_m},
                         {"map_radius", source.map_radius_m},
                         {"centerline_points", map::HdMapOptions{}.centerline_points},
                         {"num_modes", scene::kMaxModes}};
  meta_json["reference_track_id"] = meta.nodes.empty() ? "" : meta.nodes[0].track_id;
  meta_json["origin_city"] = {meta.origin_x_city_m, meta.origin_y_city_m};
  meta_json["theta"] = meta.theta_rad;
  meta_json["num_nodes"] = n;
  meta_json["num_predicted"] = num_predicted;
  meta_json["av_index"] = encoded.av_index;
  meta_json["agent_index"] = encoded.agent_index;
  meta_json["num_lane_segments"] = num_lanes;
  meta_json["num_lane_actor_edges"] = static_cast<int64_t>(pairs.lane.size());
  meta_json["num_agent_edges"] = encoded.input.edge_index.size(1);
  meta_json["num_agent_edges_t49_within_local_radius"] = aa.steps[scene::kNowStep].edges;
  meta_json["num_map_polylines"] = [&] {
    std::map<int64_t, bool> ids;
    for (const map::LaneSegment& s : encoded.lane_segments) {
      ids[s.polyline_id] = true;
    }
    return static_cast<int64_t>(ids.size());
  }();
  meta_json["near_threshold_m"] = kNearThresholdM;
  meta_json["near_threshold_lane_actor"] = near_lane_actor;
  meta_json["near_threshold_agent_agent"] = nlohmann::json::array();
  for (const std::vector<double>& entry : aa.near_threshold) {
    meta_json["near_threshold_agent_agent"].push_back({static_cast<int64_t>(entry[0]),
                                                       static_cast<int64_t>(entry[1]),
                                                       static_cast<int64_t>(entry[2]), entry[3]});
  }
  meta_json["checksums"] = {{"sum_positions", Sum(positions)},
                            {"sum_x", Sum(x)},
                            {"sum_abs_x", sum_abs_x},
                            {"sum_y", Sum(y)},
                            {"sum_rotate_angles", Sum(Doubles(encoded.input.rotate_angles))},
                            {"sum_lane_positions", Sum(lane_positions)},
                            {"sum_lane_vectors", Sum(lane_vectors)},
                            {"sum_lane_actor_vectors", {sum_lane_actor_x, sum_lane_actor_y}},
                            {"sum_bos", sum_bos},
                            {"sum_history_valid", sum_history_valid},
                            {"sum_future_targets", sum_future_targets}};
  {
    absl::StatusOr<std::unique_ptr<OutputFile>> file = Open(out_dir / "meta.json");
    if (!file.ok()) return file.status();
    (*file)->stream() << meta_json.dump(1) << "\n";
    if (absl::Status status = finish(*std::move(file)); !status.ok()) return status;
  }

  summary.facts = {
      absl::StrCat(n, " nodes (", num_predicted, " predicted, ", meta.dropped_track_ids.size(),
                   " agents dropped: not observed now)"),
      absl::StrCat(num_lanes, " lane segments from ", meta_json["num_map_polylines"].get<int64_t>(),
                   " polylines within ", source.map_radius_m, " m"),
      absl::StrCat(pairs.lane.size(), " lane-actor pairs"),
      absl::StrCat(encoded.input.edge_index.size(1), " agent-agent edges, ",
                   aa.steps[scene::kNowStep].edges, " within ", options.local_radius_m,
                   " m at step ", scene::kNowStep),
  };
  return summary;
}

absl::StatusOr<WriteSummary> WriteOsmReference(const map::OsmLanes& lanes,
                                               absl::Span<const map::Point2> agents_now,
                                               const std::filesystem::path& osm_file,
                                               const std::filesystem::path& out_dir,
                                               const OsmWriteOptions& options) {
  absl::StatusOr<map::LaneIndex> index =
      map::LaneIndex::Build(lanes.polylines, map::RegionCacheOptions().region.index);
  if (!index.ok()) {
    return absl::Status(index.status().code(),
                        absl::StrCat(osm_file.string(), ": ", index.status().message()));
  }
  const std::vector<int32_t> selected = index->SegmentsNear(agents_now, options.radius_m);
  if (selected.empty()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: does not cover the scene: no road segment within %g m of its %d agents observed now "
        "(%d road polylines in the file)",
        osm_file.string(), options.radius_m, static_cast<int>(agents_now.size()),
        static_cast<int>(lanes.polylines.size())));
  }
  if (absl::Status status = MakeOutputDir(out_dir); !status.ok()) return status;
  std::map<int64_t, bool> oneway;
  for (const map::LanePolyline& line : lanes.polylines) oneway[line.id] = line.oneway;

  WriteSummary summary;
  int64_t intersections = 0;
  {
    absl::StatusOr<std::unique_ptr<OutputFile>> file =
        Open(out_dir / absl::StrCat("lanes_", options.name, ".csv"));
    if (!file.ok()) return file.status();
    std::ofstream& out = (*file)->stream();
    out << "way_id,segment,start_x,start_y,dx,dy,is_intersection,turn_direction,traffic_control,"
           "oneway,min_agent_dist\n";
    for (const map::LaneSegment& segment : index->Segments(selected)) {
      double nearest = INFINITY;
      for (const map::Point2& agent : agents_now) {
        nearest = std::min(nearest, std::hypot(segment.start_city_m.x_m - agent.x_m,
                                               segment.start_city_m.y_m - agent.y_m));
      }
      intersections += segment.is_intersection;
      out << absl::StrCat(segment.polyline_id, ",", segment.segment_index, ",",
                          M6(segment.start_city_m.x_m), ",", M6(segment.start_city_m.y_m), ",",
                          M6(segment.end_city_m.x_m - segment.start_city_m.x_m), ",",
                          M6(segment.end_city_m.y_m - segment.start_city_m.y_m), ",",
                          static_cast<int>(segment.is_intersection), ",0,0,",
                          oneway[segment.polyline_id] ? 1 : 0, ",", M6(nearest), "\n");
    }
    summary.files.push_back((*file)->path());
    if (absl::Status status = (*file)->Close(); !status.ok()) return status;
  }
  {
    absl::StatusOr<std::unique_ptr<OutputFile>> file =
        Open(out_dir / absl::StrCat("markers_", options.name, ".csv"));
    if (!file.ok()) return file.status();
    std::ofstream& out = (*file)->stream();
    out << "node_id,x,y\n";
    for (const map::OsmMarker& marker : lanes.markers) {
      out << absl::StrCat(marker.node_id, ",", M6(marker.position_city_m.x_m), ",",
                          M6(marker.position_city_m.y_m), "\n");
    }
    summary.files.push_back((*file)->path());
    if (absl::Status status = (*file)->Close(); !status.ok()) return status;
  }
  summary.facts = {
      absl::StrCat(selected.size(), " segments within ", options.radius_m, " m of ",
                   agents_now.size(), " agents (", intersections, " at intersections)"),
      absl::StrCat(lanes.markers.size(), " markers, ", lanes.polylines.size(),
                   " road polylines in the file"),
  };
  return summary;
}

}  // namespace hivt::inspect

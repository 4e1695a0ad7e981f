#include "inspect/compare.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <system_error>
#include <tuple>
#include <utility>

#include <absl/strings/numbers.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>
#include <absl/strings/str_join.h>
#include <absl/strings/str_split.h>
#include <nlohmann/json.hpp>

#include "common/csv.h"
#include "common/status_macros.h"
#include "scene/frame.h"
#include "scene/scene_input.h"

namespace hivt::inspect {
namespace {

// fixtures/preprocess/README.md "Tolerances": 1e-4 m against the tensors, 2e-6 m more against the
// 6-decimal CSVs; angles 1e-6 rad through wrap(); checksums 1e-6 relative.
constexpr double kPositionTolM = 1e-4 + 2e-6;
constexpr double kAngleTolRad = 1e-6;
constexpr double kChecksumRel = 1e-6;
// fixtures/osm/README.md: positions and vectors 1e-4 m; row set exact except within 1e-4 m of R.
constexpr double kOsmTolM = 1e-4;

std::string Num(double v) { return absl::StrFormat("%.9g", v); }

// Collects the column results of one comparison in first-use order.
class Collector {
 public:
  explicit Collector(CompareReport* report) : report_(report) {}

  ColumnResult& Column(const std::string& file, const std::string& column,
                       const std::string& tolerance, bool numeric) {
    const auto key = std::make_pair(file, column);
    auto it = index_.find(key);
    if (it == index_.end()) {
      it = index_.emplace(key, report_->columns.size()).first;
      ColumnResult result;
      result.file = file;
      result.column = column;
      result.tolerance = tolerance;
      result.numeric = numeric;
      report_->columns.push_back(std::move(result));
    }
    return report_->columns[it->second];
  }

  static void Fail(ColumnResult& column, const std::string& problem) {
    if (++column.mismatches == 1) column.first_problem = problem;
  }

  // |expected - actual| <= tolerance.
  void Number(const std::string& file, const std::string& column, const std::string& tol_text,
              double expected, double actual, double tolerance, const std::string& where) {
    ColumnResult& c = Column(file, column, tol_text, true);
    ++c.compared;
    const double diff = std::abs(expected - actual);
    c.worst = std::max(c.worst, diff);
    if (!(diff <= tolerance)) {
      Fail(c, absl::StrCat(where, ": expected ", Num(expected), ", actual ", Num(actual)));
    }
  }
  void Angle(const std::string& file, const std::string& column, double expected, double actual,
             const std::string& where) {
    ColumnResult& c = Column(file, column, "1e-6 rad (wrapped)", true);
    ++c.compared;
    const double diff = std::abs(scene::WrapAngle(expected - actual));
    c.worst = std::max(c.worst, diff);
    if (!(diff <= kAngleTolRad)) {
      Fail(c, absl::StrCat(where, ": expected ", Num(expected), ", actual ", Num(actual)));
    }
  }
  void Exact(const std::string& file, const std::string& column, const std::string& expected,
             const std::string& actual, const std::string& where) {
    ColumnResult& c = Column(file, column, "exact", false);
    ++c.compared;
    if (expected != actual) {
      Fail(c, absl::StrCat(where, ": expected '", expected, "', actual '", actual, "'"));
    }
  }
  // Counts equal, or within `allowance` of the exempt pairs that may go either way.
  void Count(const std::string& file, const std::string& column, int64_t expected, int64_t actual,
             int64_t allowance, const std::string& where, bool exemptible = true) {
    ColumnResult& c =
        Column(file, column, exemptible ? "exact (near-threshold exempt)" : "exact", false);
    ++c.compared;
    const int64_t diff = std::abs(expected - actual);
    if (diff == 0) return;
    if (diff <= allowance) {
      ++c.exempt;
      return;
    }
    Fail(c, absl::StrCat(where, ": expected ", expected, ", actual ", actual,
                         allowance > 0 ? absl::StrCat(" (", allowance, " exempt pairs)") : ""));
  }
  // Strings of '0'/'1' per character; characters for which `exempt(i)` holds may differ.
  template <typename Exempt>
  void Mask(const std::string& file, const std::string& column, const std::string& expected,
            const std::string& actual, Exempt exempt, const std::string& where) {
    ColumnResult& c = Column(file, column, "exact (near-threshold exempt)", false);
    ++c.compared;
    if (expected.size() != actual.size()) {
      Fail(c, absl::StrCat(where, ": ", expected.size(), " characters expected, ", actual.size(),
                           " actual"));
      return;
    }
    for (size_t i = 0; i < expected.size(); ++i) {
      if (expected[i] == actual[i]) continue;
      if (exempt(static_cast<int64_t>(i))) {
        ++c.exempt;
        continue;
      }
      Fail(c, absl::StrCat(where, ": character ", i, " expected '", expected.substr(i, 1),
                           "', actual '", actual.substr(i, 1), "'"));
      return;
    }
  }
  // A row present on one side only.
  void Row(const std::string& file, bool exempt, const std::string& problem) {
    ColumnResult& c = Column(file, "(rows)", "exact row set", false);
    if (exempt) {
      ++c.exempt;
    } else {
      Fail(c, problem);
    }
  }
  void RowsCompared(const std::string& file, int64_t count) {
    Column(file, "(rows)", "exact row set", false).compared += count;
  }

 private:
  CompareReport* report_;
  std::map<std::pair<std::string, std::string>, size_t> index_;
};

absl::StatusOr<nlohmann::json> ReadJson(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat(path.string(), ": cannot open"));
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path.string(), ": not JSON: ", e.what()));
  }
}

absl::StatusOr<CsvTable> ReadTable(const std::filesystem::path& path,
                                   const std::vector<std::string>& columns) {
  HIVT_ASSIGN_OR_RETURN(CsvTable table, CsvTable::Read(path));
  HIVT_RETURN_IF_ERROR(table.RequireColumns(columns));
  return table;
}

// Every cell of `columns` parses as a number (so that later reads cannot fail).
absl::Status CheckNumeric(const CsvTable& table, const std::vector<std::string>& columns) {
  for (size_t r = 0; r < table.num_rows(); ++r) {
    for (const std::string& column : columns) {
      HIVT_ASSIGN_OR_RETURN(double value, table.Double(r, column));
      (void)value;
    }
  }
  return absl::OkStatus();
}
absl::Status CheckIntegers(const CsvTable& table, const std::vector<std::string>& columns) {
  for (size_t r = 0; r < table.num_rows(); ++r) {
    for (const std::string& column : columns) {
      HIVT_ASSIGN_OR_RETURN(int64_t value, table.Int(r, column));
      (void)value;
    }
  }
  return absl::OkStatus();
}
absl::Status CheckMask(const CsvTable& table, const std::string& column) {
  for (size_t r = 0; r < table.num_rows(); ++r) {
    if (table.Text(r, column).find_first_not_of("01") != std::string::npos) {
      return absl::InvalidArgumentError(
          absl::StrCat(table.Where(r, column), ": expected a string of 0 and 1"));
    }
  }
  return absl::OkStatus();
}
absl::Status CheckInDegrees(const CsvTable& table) {
  for (size_t r = 0; r < table.num_rows(); ++r) {
    const std::string& text = table.Text(r, "in_degree");
    if (text.empty()) continue;
    for (absl::string_view part : absl::StrSplit(text, ' ')) {
      int64_t value = 0;
      if (!absl::SimpleAtoi(part, &value)) {
        return absl::InvalidArgumentError(absl::StrCat(
            table.Where(r, "in_degree"), ": expected space-separated integers, got '", text, "'"));
      }
    }
  }
  return absl::OkStatus();
}

double D(const CsvTable& table, size_t row, const std::string& column) {
  return *table.Double(row, column);  // checked by CheckNumeric
}
int64_t I(const CsvTable& table, size_t row, const std::string& column) {
  return *table.Int(row, column);  // checked by CheckIntegers
}

std::vector<int64_t> InDegrees(const std::string& text) {
  std::vector<int64_t> values;
  if (text.empty()) return values;
  for (absl::string_view part : absl::StrSplit(text, ' ')) {
    int64_t value = 0;
    (void)absl::SimpleAtoi(part, &value);
    values.push_back(value);
  }
  return values;
}

// ---- fixtures/preprocess ----

const std::vector<std::string> kAgentColumns = {"node",
                                                "track_id",
                                                "object_type",
                                                "type_index",
                                                "category",
                                                "is_reference",
                                                "is_av",
                                                "num_valid_history",
                                                "predict",
                                                "heading_source",
                                                "rotate_angle",
                                                "heading_city",
                                                "current_city_x",
                                                "current_city_y",
                                                "current_x",
                                                "current_y",
                                                "num_target_steps",
                                                "lane_edges",
                                                "lane_edge_sum_x",
                                                "lane_edge_sum_y",
                                                "aa_sources_t49"};
const std::vector<std::string> kAgentExact = {"node",           "track_id",          "object_type",
                                              "type_index",     "category",          "is_reference",
                                              "is_av",          "num_valid_history", "predict",
                                              "heading_source", "num_target_steps"};
const std::vector<std::string> kAgentNumeric = {
    "node",         "type_index",      "category",
    "is_reference", "is_av",           "num_valid_history",
    "predict",      "heading_source",  "rotate_angle",
    "heading_city", "current_city_x",  "current_city_y",
    "current_x",    "current_y",       "num_target_steps",
    "lane_edges",   "lane_edge_sum_x", "lane_edge_sum_y"};
const std::vector<std::string> kStepColumns = {"node", "t", "bos", "pos_x", "pos_y", "dx", "dy"};
const std::vector<std::string> kFutureColumns = {"node", "k", "y_x", "y_y"};
const std::vector<std::string> kLaneColumns = {
    "lane",  "polyline_id",     "segment",        "pos_x",           "pos_y",           "vec_x",
    "vec_y", "is_intersection", "turn_direction", "traffic_control", "num_agent_edges", "agents"};
const std::vector<std::string> kLaneNumeric = {
    "lane",  "polyline_id",     "segment",        "pos_x",           "pos_y",          "vec_x",
    "vec_y", "is_intersection", "turn_direction", "traffic_control", "num_agent_edges"};
const std::vector<std::string> kAaColumns = {"t", "valid_agents", "valid_pairs", "edges",
                                             "in_degree"};

using LaneKey = std::pair<int64_t, int64_t>;  // polyline_id, segment

struct PreprocessSide {
  nlohmann::json meta;
  CsvTable agents, steps, future, lanes, aa;
};

absl::StatusOr<PreprocessSide> ReadPreprocessSide(const std::filesystem::path& dir) {
  PreprocessSide side;
  HIVT_ASSIGN_OR_RETURN(side.meta, ReadJson(dir / "meta.json"));
  HIVT_ASSIGN_OR_RETURN(side.agents, ReadTable(dir / "agents.csv", kAgentColumns));
  HIVT_RETURN_IF_ERROR(CheckNumeric(side.agents, kAgentNumeric));
  HIVT_RETURN_IF_ERROR(CheckMask(side.agents, "aa_sources_t49"));
  HIVT_ASSIGN_OR_RETURN(side.steps, ReadTable(dir / "agent_steps.csv", kStepColumns));
  HIVT_RETURN_IF_ERROR(CheckNumeric(side.steps, kStepColumns));
  HIVT_RETURN_IF_ERROR(CheckIntegers(side.steps, {"node", "t", "bos"}));
  HIVT_ASSIGN_OR_RETURN(side.future, ReadTable(dir / "future.csv", kFutureColumns));
  HIVT_RETURN_IF_ERROR(CheckNumeric(side.future, kFutureColumns));
  HIVT_RETURN_IF_ERROR(CheckIntegers(side.future, {"node", "k"}));
  HIVT_ASSIGN_OR_RETURN(side.lanes, ReadTable(dir / "lanes.csv", kLaneColumns));
  HIVT_RETURN_IF_ERROR(CheckNumeric(side.lanes, kLaneNumeric));
  HIVT_RETURN_IF_ERROR(CheckIntegers(side.lanes, {"lane", "polyline_id", "segment"}));
  HIVT_RETURN_IF_ERROR(CheckMask(side.lanes, "agents"));
  HIVT_ASSIGN_OR_RETURN(side.aa, ReadTable(dir / "aa_steps.csv", kAaColumns));
  HIVT_RETURN_IF_ERROR(CheckIntegers(side.aa, {"t", "valid_agents", "valid_pairs", "edges"}));
  HIVT_RETURN_IF_ERROR(CheckInDegrees(side.aa));
  for (const char* key : {"num_nodes", "theta", "origin_city"}) {
    if (!side.meta.contains(key)) {
      return absl::InvalidArgumentError(
          absl::StrCat((dir / "meta.json").string(), ": missing key ", key));
    }
  }
  return side;
}

// Near-threshold pairs that either side lists (fixture README): lane-actor pairs as
// (polyline_id, segment, node) with their distance, agent-agent pairs as (t, source, target).
struct Exemptions {
  std::map<std::tuple<int64_t, int64_t, int64_t>, double> lane_actor;
  std::set<std::tuple<int64_t, int64_t, int64_t>> agent_agent;

  bool LaneActor(const LaneKey& lane, int64_t node) const {
    return lane_actor.count({lane.first, lane.second, node}) > 0;
  }
  int64_t LaneActorOfNode(int64_t node, double* distance_sum) const {
    int64_t count = 0;
    for (const auto& [key, distance] : lane_actor) {
      if (std::get<2>(key) != node) continue;
      ++count;
      *distance_sum += distance;
    }
    return count;
  }
  int64_t LaneActorOfLane(const LaneKey& lane) const {
    int64_t count = 0;
    for (const auto& entry : lane_actor) {
      if (std::get<0>(entry.first) == lane.first && std::get<1>(entry.first) == lane.second) {
        ++count;
      }
    }
    return count;
  }
  int64_t AgentAgentAt(int64_t t, int64_t target = -1) const {
    int64_t count = 0;
    for (const auto& key : agent_agent) {
      if (std::get<0>(key) == t && (target < 0 || std::get<2>(key) == target)) ++count;
    }
    return count;
  }
};

absl::Status AddExemptions(const PreprocessSide& side, const std::filesystem::path& dir,
                           Exemptions* exemptions) {
  std::vector<LaneKey> lane_keys;
  for (size_t r = 0; r < side.lanes.num_rows(); ++r) {
    lane_keys.emplace_back(I(side.lanes, r, "polyline_id"), I(side.lanes, r, "segment"));
  }
  const std::string meta = (dir / "meta.json").string();
  try {
    if (side.meta.contains("near_threshold_lane_actor")) {
      for (const auto& entry : side.meta["near_threshold_lane_actor"]) {
        const int64_t lane = entry.at(0).get<int64_t>();
        const int64_t node = entry.at(1).get<int64_t>();
        const double distance = entry.at(2).get<double>();
        if (lane < 0 || lane >= static_cast<int64_t>(lane_keys.size())) continue;
        exemptions->lane_actor[{lane_keys[lane].first, lane_keys[lane].second, node}] = distance;
      }
    }
    if (side.meta.contains("near_threshold_agent_agent")) {
      for (const auto& entry : side.meta["near_threshold_agent_agent"]) {
        exemptions->agent_agent.insert(
            {entry.at(0).get<int64_t>(), entry.at(1).get<int64_t>(), entry.at(2).get<int64_t>()});
      }
    }
  } catch (const nlohmann::json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(meta, ": near_threshold lists: ", e.what()));
  }
  return absl::OkStatus();
}

void CompareAgents(const PreprocessSide& e, const PreprocessSide& a, const Exemptions& ex,
                   Collector& out) {
  const std::string file = "agents.csv";
  out.RowsCompared(file, static_cast<int64_t>(std::min(e.agents.num_rows(), a.agents.num_rows())));
  if (e.agents.num_rows() != a.agents.num_rows()) {
    out.Row(file, false,
            absl::StrCat(e.agents.num_rows(), " nodes expected, ", a.agents.num_rows(), " actual"));
  }
  for (size_t r = 0; r < std::min(e.agents.num_rows(), a.agents.num_rows()); ++r) {
    const int64_t node = static_cast<int64_t>(r);
    const std::string where = absl::StrCat("node ", r);
    for (const std::string& column : kAgentExact) {
      out.Exact(file, column, e.agents.Text(r, column), a.agents.Text(r, column), where);
    }
    for (const char* column : {"rotate_angle", "heading_city"}) {
      out.Angle(file, column, D(e.agents, r, column), D(a.agents, r, column), where);
    }
    for (const char* column : {"current_city_x", "current_city_y", "current_x", "current_y"}) {
      out.Number(file, column, "1e-4 m + 2e-6 m", D(e.agents, r, column), D(a.agents, r, column),
                 kPositionTolM, where);
    }
    double exempt_distance = 0.0;
    const int64_t exempt_pairs = ex.LaneActorOfNode(node, &exempt_distance);
    const int64_t edges = I(e.agents, r, "lane_edges");
    out.Count(file, "lane_edges", edges, I(a.agents, r, "lane_edges"), exempt_pairs, where);
    // A sum of `edges` vectors of 1e-4 m each, written with 4 decimals; an exempt pair may add
    // or remove a whole vector (its length is the listed distance).
    const double sum_tol = 1e-4 * static_cast<double>(edges) + 1e-4 + exempt_distance;
    for (const char* column : {"lane_edge_sum_x", "lane_edge_sum_y"}) {
      out.Number(file, column, "1e-4 m per lane-actor pair", D(e.agents, r, column),
                 D(a.agents, r, column), sum_tol, where);
    }
    out.Mask(
        file, "aa_sources_t49", e.agents.Text(r, "aa_sources_t49"),
        a.agents.Text(r, "aa_sources_t49"),
        [&](int64_t source) {
          return ex.agent_agent.count({scene::kNowStep, source, node}) > 0;
        },
        where);
  }
}

template <typename Key, typename MakeKey>
std::map<Key, size_t> Keyed(const CsvTable& table, MakeKey make_key) {
  std::map<Key, size_t> rows;
  for (size_t r = 0; r < table.num_rows(); ++r) rows.emplace(make_key(table, r), r);
  return rows;
}

// Rows matched by key; `compare(e_row, a_row, where)` for each pair; one-sided rows reported.
template <typename Key, typename MakeKey, typename Describe, typename CompareRow,
          typename ExemptRow>
void CompareKeyed(const std::string& file, const CsvTable& e, const CsvTable& a, MakeKey make_key,
                  Describe describe, CompareRow compare, ExemptRow exempt_missing,
                  ExemptRow exempt_extra, Collector& out) {
  const std::map<Key, size_t> expected = Keyed<Key>(e, make_key);
  const std::map<Key, size_t> actual = Keyed<Key>(a, make_key);
  int64_t matched = 0;
  for (const auto& [key, row] : expected) {
    const auto it = actual.find(key);
    if (it == actual.end()) {
      out.Row(file, exempt_missing(key, row), absl::StrCat(describe(key), ": missing from actual"));
      continue;
    }
    ++matched;
    compare(row, it->second, describe(key));
  }
  for (const auto& [key, row] : actual) {
    if (expected.count(key) == 0) {
      out.Row(file, exempt_extra(key, row), absl::StrCat(describe(key), ": not in expected"));
    }
  }
  out.RowsCompared(file, matched);
}

void ComparePreprocess(const PreprocessSide& e, const PreprocessSide& a, const Exemptions& ex,
                       Collector& out) {
  CompareAgents(e, a, ex, out);

  using NodeStep = std::pair<int64_t, int64_t>;
  auto never = [](const auto&, size_t) { return false; };
  {
    const std::string file = "agent_steps.csv";
    CompareKeyed<NodeStep>(
        file, e.steps, a.steps,
        [](const CsvTable& t, size_t r) {
          return NodeStep{I(t, r, "node"), I(t, r, "t")};
        },
        [](const NodeStep& k) { return absl::StrCat("node ", k.first, " t ", k.second); },
        [&](size_t re, size_t ra, const std::string& where) {
          out.Exact(file, "bos", e.steps.Text(re, "bos"), a.steps.Text(ra, "bos"), where);
          for (const char* column : {"pos_x", "pos_y", "dx", "dy"}) {
            out.Number(file, column, "1e-4 m + 2e-6 m", D(e.steps, re, column),
                       D(a.steps, ra, column), kPositionTolM, where);
          }
        },
        never, never, out);
  }
  {
    const std::string file = "future.csv";
    CompareKeyed<NodeStep>(
        file, e.future, a.future,
        [](const CsvTable& t, size_t r) {
          return NodeStep{I(t, r, "node"), I(t, r, "k")};
        },
        [](const NodeStep& k) { return absl::StrCat("node ", k.first, " k ", k.second); },
        [&](size_t re, size_t ra, const std::string& where) {
          for (const char* column : {"y_x", "y_y"}) {
            out.Number(file, column, "1e-4 m + 2e-6 m", D(e.future, re, column),
                       D(a.future, ra, column), kPositionTolM, where);
          }
        },
        never, never, out);
  }
  {
    const std::string file = "lanes.csv";
    // A lane on one side only is exempt when every pair it has there is a near-threshold pair.
    auto all_pairs_exempt = [&](const CsvTable& table) {
      return [&ex, &table](const LaneKey& key, size_t row) {
        const std::string& agents = table.Text(row, "agents");
        for (size_t node = 0; node < agents.size(); ++node) {
          if (agents[node] == '1' && !ex.LaneActor(key, static_cast<int64_t>(node))) return false;
        }
        return true;
      };
    };
    const bool same_rows = e.lanes.num_rows() == a.lanes.num_rows();
    CompareKeyed<LaneKey>(
        file, e.lanes, a.lanes,
        [](const CsvTable& t, size_t r) {
          return LaneKey{I(t, r, "polyline_id"), I(t, r, "segment")};
        },
        [](const LaneKey& k) { return absl::StrCat("polyline ", k.first, " segment ", k.second); },
        [&](size_t re, size_t ra, const std::string& where) {
          const LaneKey key{I(e.lanes, re, "polyline_id"), I(e.lanes, re, "segment")};
          if (same_rows)
            out.Exact(file, "lane", e.lanes.Text(re, "lane"), a.lanes.Text(ra, "lane"), where);
          for (const char* column : {"pos_x", "pos_y", "vec_x", "vec_y"}) {
            out.Number(file, column, "1e-4 m + 2e-6 m", D(e.lanes, re, column),
                       D(a.lanes, ra, column), kPositionTolM, where);
          }
          for (const char* column : {"is_intersection", "turn_direction", "traffic_control"}) {
            out.Exact(file, column, e.lanes.Text(re, column), a.lanes.Text(ra, column), where);
          }
          out.Count(file, "num_agent_edges", I(e.lanes, re, "num_agent_edges"),
                    I(a.lanes, ra, "num_agent_edges"), ex.LaneActorOfLane(key), where);
          out.Mask(
              file, "agents", e.lanes.Text(re, "agents"), a.lanes.Text(ra, "agents"),
              [&](int64_t node) { return ex.LaneActor(key, node); }, where);
        },
        all_pairs_exempt(e.lanes), all_pairs_exempt(a.lanes), out);
  }
  {
    const std::string file = "aa_steps.csv";
    CompareKeyed<int64_t>(
        file, e.aa, a.aa, [](const CsvTable& t, size_t r) { return I(t, r, "t"); },
        [](int64_t t) { return absl::StrCat("t ", t); },
        [&](size_t re, size_t ra, const std::string& where) {
          const int64_t t = I(e.aa, re, "t");
          for (const char* column : {"valid_agents", "valid_pairs"}) {
            out.Count(file, column, I(e.aa, re, column), I(a.aa, ra, column), 0, where, false);
          }
          out.Count(file, "edges", I(e.aa, re, "edges"), I(a.aa, ra, "edges"), ex.AgentAgentAt(t),
                    where);
          const std::vector<int64_t> want = InDegrees(e.aa.Text(re, "in_degree"));
          const std::vector<int64_t> got = InDegrees(a.aa.Text(ra, "in_degree"));
          if (want.size() != got.size()) {
            ColumnResult& c = out.Column(file, "in_degree", "exact (near-threshold exempt)", false);
            ++c.compared;
            Collector::Fail(c, absl::StrCat(where, ": ", want.size(), " nodes expected, ",
                                            got.size(), " actual"));
            return;
          }
          for (size_t i = 0; i < want.size(); ++i) {
            out.Count(file, "in_degree", want[i], got[i],
                      ex.AgentAgentAt(t, static_cast<int64_t>(i)),
                      absl::StrCat(where, " node ", i));
          }
        },
        never, never, out);
  }

  // meta.json
  const std::string file = "meta.json";
  auto json_text = [](const nlohmann::json& meta, const char* key) {
    return meta.contains(key) ? meta[key].dump() : std::string("(absent)");
  };
  for (const char* key : {"reference_track_id", "num_nodes", "num_predicted", "av_index",
                          "agent_index", "num_agent_edges", "num_map_polylines"}) {
    out.Exact(file, key, json_text(e.meta, key), json_text(a.meta, key), key);
  }
  for (const char* key : {"map_radius", "local_radius", "history_steps", "future_steps"}) {
    const auto value = [&](const nlohmann::json& meta) {
      return meta.contains("config") && meta["config"].contains(key) ? meta["config"][key].dump()
                                                                     : std::string("(absent)");
    };
    out.Exact(file, absl::StrCat("config.", key), value(e.meta), value(a.meta), key);
  }
  auto count_of = [](const nlohmann::json& meta, const char* key) -> int64_t {
    return meta.contains(key) && meta[key].is_number_integer() ? meta[key].get<int64_t>() : -1;
  };
  const int64_t lane_actor_exempt = static_cast<int64_t>(ex.lane_actor.size());
  out.Count(file, "num_lane_segments", count_of(e.meta, "num_lane_segments"),
            count_of(a.meta, "num_lane_segments"), lane_actor_exempt, "num_lane_segments");
  out.Count(file, "num_lane_actor_edges", count_of(e.meta, "num_lane_actor_edges"),
            count_of(a.meta, "num_lane_actor_edges"), lane_actor_exempt, "num_lane_actor_edges");
  out.Count(file, "num_agent_edges_t49_within_local_radius",
            count_of(e.meta, "num_agent_edges_t49_within_local_radius"),
            count_of(a.meta, "num_agent_edges_t49_within_local_radius"),
            ex.AgentAgentAt(scene::kNowStep), "num_agent_edges_t49_within_local_radius");
  try {
    for (int c = 0; c < 2; ++c) {
      out.Number(file, c == 0 ? "origin_city[0]" : "origin_city[1]", "1e-4 m",
                 e.meta["origin_city"].at(c).get<double>(),
                 a.meta["origin_city"].at(c).get<double>(), 1e-4, "origin_city");
    }
    out.Angle(file, "theta", e.meta["theta"].get<double>(), a.meta["theta"].get<double>(), "theta");
    double exempt_distance = 0.0;
    for (const auto& entry : ex.lane_actor) exempt_distance += entry.second;
    if (e.meta.contains("checksums") && a.meta.contains("checksums")) {
      for (const auto& [key, want] : e.meta["checksums"].items()) {
        const std::string column = "checksums." + key;
        if (!a.meta["checksums"].contains(key)) {
          out.Exact(file, column, want.dump(), "(absent)", key);
          continue;
        }
        const nlohmann::json& got = a.meta["checksums"][key];
        if (want.is_number_integer() && got.is_number_integer()) {
          out.Count(file, column, want.get<int64_t>(), got.get<int64_t>(), 0, key, false);
          continue;
        }
        const std::vector<double> wants = want.is_array() ? want.get<std::vector<double>>()
                                                          : std::vector<double>{want.get<double>()};
        const std::vector<double> gots = got.is_array() ? got.get<std::vector<double>>()
                                                        : std::vector<double>{got.get<double>()};
        if (wants.size() != gots.size()) {
          out.Exact(file, column, want.dump(), got.dump(), key);
          continue;
        }
        for (size_t i = 0; i < wants.size(); ++i) {
          const double tol = kChecksumRel * std::max(std::abs(wants[i]), 1.0) +
                             (key == "sum_lane_actor_vectors" ? exempt_distance : 0.0);
          out.Number(file, column, "1e-6 relative", wants[i], gots[i], tol,
                     wants.size() > 1 ? absl::StrCat(key, "[", i, "]") : key);
        }
      }
    }
  } catch (const nlohmann::json::exception& err) {
    ColumnResult& c = out.Column(file, "(format)", "readable", false);
    Collector::Fail(c, absl::StrCat("meta.json: ", err.what()));
  }
}

// ---- fixtures/osm ----

const std::vector<std::string> kOsmLaneColumns = {
    "way_id",         "segment",         "start_x", "start_y",       "dx", "dy", "is_intersection",
    "turn_direction", "traffic_control", "oneway",  "min_agent_dist"};
const std::vector<std::string> kMarkerColumns = {"node_id", "x", "y"};

// Source names of a directory's lanes_<name>.csv files.
std::vector<std::string> OsmSources(const std::filesystem::path& dir) {
  std::vector<std::string> names;
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator(dir, error)) {
    const std::string file = entry.path().filename().string();
    if (file.rfind("lanes_", 0) == 0 && entry.path().extension() == ".csv" && file.size() > 10) {
      names.push_back(file.substr(6, file.size() - 10));
    }
  }
  std::sort(names.begin(), names.end());
  return names;
}

absl::Status CompareOsmSource(const std::filesystem::path& expected_dir,
                              const std::filesystem::path& actual_dir, const std::string& name,
                              const CompareOptions& options, Collector& out) {
  const std::string lanes_file = absl::StrCat("lanes_", name, ".csv");
  HIVT_ASSIGN_OR_RETURN(CsvTable e, ReadTable(expected_dir / lanes_file, kOsmLaneColumns));
  HIVT_ASSIGN_OR_RETURN(CsvTable a, ReadTable(actual_dir / lanes_file, kOsmLaneColumns));
  for (const CsvTable* table : {&e, &a}) {
    HIVT_RETURN_IF_ERROR(CheckNumeric(*table, kOsmLaneColumns));
    HIVT_RETURN_IF_ERROR(CheckIntegers(*table, {"way_id", "segment"}));
  }
  const double radius = options.osm_radius_m;
  auto near_radius = [radius](const CsvTable& table, size_t row) {
    return std::abs(D(table, row, "min_agent_dist") - radius) <= kOsmTolM;
  };
  // Expected rows beyond the compared receptive field are not part of the comparison.
  std::map<LaneKey, size_t> expected, actual;
  for (size_t r = 0; r < e.num_rows(); ++r) {
    if (D(e, r, "min_agent_dist") >= radius + kOsmTolM) continue;
    expected.emplace(LaneKey{I(e, r, "way_id"), I(e, r, "segment")}, r);
  }
  for (size_t r = 0; r < a.num_rows(); ++r) {
    actual.emplace(LaneKey{I(a, r, "way_id"), I(a, r, "segment")}, r);
  }
  auto describe = [](const LaneKey& k) {
    return absl::StrCat("way ", k.first, " segment ", k.second);
  };
  int64_t matched = 0;
  for (const auto& [key, re] : expected) {
    const auto it = actual.find(key);
    if (it == actual.end()) {
      out.Row(lanes_file, near_radius(e, re),
              absl::StrCat(describe(key), " (min_agent_dist ", e.Text(re, "min_agent_dist"),
                           "): missing from actual"));
      continue;
    }
    ++matched;
    const size_t ra = it->second;
    const std::string where = describe(key);
    for (const char* column : {"start_x", "start_y", "dx", "dy", "min_agent_dist"}) {
      out.Number(lanes_file, column, "1e-4 m", D(e, re, column), D(a, ra, column), kOsmTolM, where);
    }
    for (const char* column : {"is_intersection", "turn_direction", "traffic_control", "oneway"}) {
      out.Count(lanes_file, column, I(e, re, column), I(a, ra, column), 0, where, false);
    }
  }
  for (const auto& [key, ra] : actual) {
    if (expected.count(key) == 0) {
      out.Row(lanes_file, near_radius(a, ra),
              absl::StrCat(describe(key), " (min_agent_dist ", a.Text(ra, "min_agent_dist"),
                           "): not in expected"));
    }
  }
  out.RowsCompared(lanes_file, matched);

  const std::string markers_file = absl::StrCat("markers_", name, ".csv");
  HIVT_ASSIGN_OR_RETURN(CsvTable me, ReadTable(expected_dir / markers_file, kMarkerColumns));
  HIVT_ASSIGN_OR_RETURN(CsvTable ma, ReadTable(actual_dir / markers_file, kMarkerColumns));
  for (const CsvTable* table : {&me, &ma}) {
    HIVT_RETURN_IF_ERROR(CheckNumeric(*table, kMarkerColumns));
    HIVT_RETURN_IF_ERROR(CheckIntegers(*table, {"node_id"}));
  }
  auto never = [](const auto&, size_t) { return false; };
  CompareKeyed<int64_t>(
      markers_file, me, ma, [](const CsvTable& t, size_t r) { return I(t, r, "node_id"); },
      [](int64_t id) { return absl::StrCat("node ", id); },
      [&](size_t re, size_t ra, const std::string& where) {
        for (const char* column : {"x", "y"}) {
          out.Number(markers_file, column, "1e-4 m", D(me, re, column), D(ma, ra, column), kOsmTolM,
                     where);
        }
      },
      never, never, out);
  return absl::OkStatus();
}

}  // namespace

bool CompareReport::ok() const { return !columns.empty() && num_mismatches() == 0; }

int64_t CompareReport::num_mismatches() const {
  int64_t count = 0;
  for (const ColumnResult& column : columns) count += column.mismatches;
  return count;
}

absl::StatusOr<CompareReport> CompareDirectories(const std::filesystem::path& expected,
                                                 const std::filesystem::path& actual,
                                                 const CompareOptions& options) {
  std::error_code error;
  for (const std::filesystem::path& dir : {expected, actual}) {
    if (!std::filesystem::is_directory(dir, error)) {
      return absl::NotFoundError(absl::StrCat(dir.string(), ": not a directory"));
    }
  }
  CompareReport report;
  Collector out(&report);
  if (std::filesystem::exists(expected / "agents.csv", error)) {
    report.kind = "preprocess";
    HIVT_ASSIGN_OR_RETURN(PreprocessSide e, ReadPreprocessSide(expected));
    HIVT_ASSIGN_OR_RETURN(PreprocessSide a, ReadPreprocessSide(actual));
    Exemptions exemptions;
    HIVT_RETURN_IF_ERROR(AddExemptions(e, expected, &exemptions));
    HIVT_RETURN_IF_ERROR(AddExemptions(a, actual, &exemptions));
    ComparePreprocess(e, a, exemptions, out);
    return report;
  }
  const std::vector<std::string> sources = OsmSources(expected);
  if (sources.empty()) {
    return absl::NotFoundError(absl::StrCat(
        expected.string(),
        ": neither agents.csv (fixtures/preprocess format) nor lanes_<name>.csv (fixtures/osm)"));
  }
  report.kind = "osm";
  const std::vector<std::string> actual_sources = OsmSources(actual);
  int compared = 0;
  for (const std::string& name : sources) {
    if (std::find(actual_sources.begin(), actual_sources.end(), name) == actual_sources.end()) {
      report.notes.push_back(
          absl::StrCat("lanes_", name, ".csv: not in ", actual.string(), ", not compared"));
      continue;
    }
    HIVT_RETURN_IF_ERROR(CompareOsmSource(expected, actual, name, options, out));
    ++compared;
  }
  for (const std::string& name : actual_sources) {
    if (std::find(sources.begin(), sources.end(), name) == sources.end()) {
      report.notes.push_back(
          absl::StrCat("lanes_", name, ".csv: not in ", expected.string(), ", not compared"));
    }
  }
  if (compared == 0) {
    return absl::NotFoundError(absl::StrCat(
        actual.string(), ": holds no OSM source of ", expected.string(), " (expected one of ",
        absl::StrJoin(sources, ", "), "; name the output with osm-lanes --name)"));
  }
  return report;
}

std::string FormatReport(const CompareReport& report) {
  std::string text = absl::StrFormat("%-16s %-40s %13s %10s %8s %6s  %s\n", "file", "column",
                                     "worst", "compared", "mismatch", "exempt", "tolerance");
  for (const ColumnResult& c : report.columns) {
    const std::string worst = c.numeric ? absl::StrFormat("%.3e", c.worst) : "-";
    absl::StrAppendFormat(&text, "%-16s %-40s %13s %10d %8d %6d  %s\n", c.file, c.column, worst,
                          c.compared, c.mismatches, c.exempt, c.tolerance);
    if (c.mismatches > 0) absl::StrAppend(&text, "    first mismatch: ", c.first_problem, "\n");
  }
  for (const std::string& note : report.notes) absl::StrAppend(&text, "note: ", note, "\n");
  absl::StrAppend(&text, report.ok() ? "PASS" : "FAIL",
                  absl::StrFormat(" (%s, %d columns, %d mismatches)\n", report.kind,
                                  report.columns.size(), report.num_mismatches()));
  return text;
}

std::string FormatReportJson(const CompareReport& report) {
  nlohmann::json json;
  json["kind"] = report.kind;
  json["pass"] = report.ok();
  json["mismatches"] = report.num_mismatches();
  json["columns"] = nlohmann::json::array();
  for (const ColumnResult& c : report.columns) {
    nlohmann::json column = {
        {"file", c.file},         {"column", c.column},         {"tolerance", c.tolerance},
        {"compared", c.compared}, {"mismatches", c.mismatches}, {"exempt", c.exempt}};
    if (c.numeric) column["worst"] = c.worst;
    if (c.mismatches > 0) column["first_mismatch"] = c.first_problem;
    json["columns"].push_back(std::move(column));
  }
  json["notes"] = report.notes;
  return json.dump(1) + "\n";
}

}  // namespace hivt::inspect

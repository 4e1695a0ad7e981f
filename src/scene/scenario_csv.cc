#include "scene/scenario_csv.h"

#include <algorithm>
#include <array>
#include <unordered_map>
#include <utility>
#include <vector>

#include <absl/strings/str_cat.h>
#include <absl/types/span.h>

#include "common/csv.h"
#include "common/region_name.h"
#include "common/status_macros.h"

namespace hivt::scene {
namespace {

constexpr int kTotalSteps = kHistorySteps + kFutureSteps;

// The columns read, by name; any others are ignored.
enum Column {
  kTrackId,
  kObjectType,
  kObjectCategory,
  kTimestep,
  kPositionX,
  kPositionY,
  kHeading,
  kVelocityX,
  kVelocityY,
  kScenarioId,
  kFocalTrackId,
  kCity,
  kNumColumns,
};
constexpr std::array<const char*, kNumColumns> kColumnNames = {
    "track_id", "object_type", "object_category", "timestep",    "position_x",     "position_y",
    "heading",  "velocity_x",  "velocity_y",      "scenario_id", "focal_track_id", "city",
};

// Correctly rounded decimal conversion (docs/spec/preprocessing.md section 0): ParseCsvNumber.
std::optional<double> ParseOptionalDouble(const std::string& text, bool* ok) {
  *ok = true;
  if (text.empty()) return std::nullopt;
  double value = 0.0;
  *ok = ParseCsvNumber(text, &value);
  return value;
}

AgentRole RoleFor(const std::string& track_id, int category) {
  if (category == 3) return AgentRole::kFocal;
  if (category == 2) return AgentRole::kScored;
  if (track_id == "AV") return AgentRole::kAv;
  return AgentRole::kOther;
}

// Builds the scenario from ParseCsv's rows: the header row maps the columns, every later row
// becomes one agent state.
class ScenarioBuilder {
 public:
  explicit ScenarioBuilder(const std::string& name) : name_(name) {}

  absl::Status AddRow(absl::Span<const std::string> fields, int line) {
    fields_ = fields;
    line_ = line;
    if (!has_header_) {
      has_header_ = true;
      return ReadHeader();
    }
    return AddState();
  }

  absl::StatusOr<ScenarioFile> Finish() && {
    if (!has_header_) return absl::InvalidArgumentError(absl::StrCat(name_, ": no header"));
    if (file_.scene.agents.empty()) {
      return absl::InvalidArgumentError(absl::StrCat(name_, ": no rows"));
    }
    return std::move(file_);
  }

 private:
  absl::Status ReadHeader() {
    column_index_.fill(-1);
    for (size_t i = 0; i < fields_.size(); ++i) {
      for (int column = 0; column < kNumColumns; ++column) {
        if (fields_[i] != kColumnNames[column]) continue;
        if (column_index_[column] >= 0) {
          return absl::InvalidArgumentError(
              absl::StrCat(name_, ":", line_, ": column ", kColumnNames[column], " appears twice"));
        }
        column_index_[column] = static_cast<int>(i);
      }
    }
    for (int column = 0; column < kNumColumns; ++column) {
      if (column_index_[column] < 0) {
        return absl::InvalidArgumentError(
            absl::StrCat(name_, ":", line_, ": missing column ", kColumnNames[column]));
      }
      needed_fields_ = std::max(needed_fields_, static_cast<size_t>(column_index_[column]) + 1);
    }
    return absl::OkStatus();
  }

  const std::string& Value(Column column) const { return fields_[column_index_[column]]; }

  absl::Status RowError(Column column, absl::string_view what) const {
    return absl::InvalidArgumentError(
        absl::StrCat(name_, ":", line_, ": column ", kColumnNames[column], ": ", what));
  }

  absl::Status AddState() {
    if (fields_.size() < needed_fields_) {
      return absl::InvalidArgumentError(absl::StrCat(name_, ":", line_, ": ", fields_.size(),
                                                     " fields, the header needs ", needed_fields_));
    }
    int timestep = 0;
    if (!ParseCsvNumber(Value(kTimestep), &timestep) || timestep < 0 || timestep >= kTotalSteps) {
      return RowError(kTimestep, absl::StrCat("expected an integer 0-", kTotalSteps - 1, ", got '",
                                              Value(kTimestep), "'"));
    }
    int category = 0;
    if (!ParseCsvNumber(Value(kObjectCategory), &category) || category < 0 || category > 3) {
      return RowError(kObjectCategory,
                      absl::StrCat("expected 0-3, got '", Value(kObjectCategory), "'"));
    }
    std::optional<ObjectType> type = ObjectTypeFromName(Value(kObjectType));
    if (!type) {
      return RowError(kObjectType, absl::StrCat("unknown type '", Value(kObjectType), "'"));
    }
    AgentState state;
    state.valid = true;
    using Required = std::pair<Column, double*>;
    for (const auto& [column, out] :
         {Required{kPositionX, &state.x_m}, Required{kPositionY, &state.y_m}}) {
      if (!ParseCsvNumber(Value(column), out)) {
        return RowError(column, absl::StrCat("not a number: '", Value(column), "'"));
      }
    }
    using Optional = std::pair<Column, std::optional<double>*>;
    for (const auto& [column, out] :
         {Optional{kHeading, &state.heading_rad}, Optional{kVelocityX, &state.velocity_x_mps},
          Optional{kVelocityY, &state.velocity_y_mps}}) {
      bool ok = true;
      *out = ParseOptionalDouble(Value(column), &ok);
      if (!ok) return RowError(column, absl::StrCat("not a number: '", Value(column), "'"));
    }

    if (file_.scenario_id.empty()) {
      file_.scenario_id = Value(kScenarioId);
      file_.focal_track_id = Value(kFocalTrackId);
      // An AV2 city name, or the name of the region a scene was made in (hivt-synth-traffic).
      file_.scene.city = CityFromCodeOrName(Value(kCity));
      if (file_.scene.city) {
        file_.scene.region = std::string(CityCode(*file_.scene.city));
      } else if (IsWellFormedRegionName(Value(kCity))) {
        file_.scene.region = Value(kCity);
      } else {
        return RowError(
            kCity, absl::StrCat("neither an AV2 city nor a region name: '", Value(kCity), "'"));
      }
      file_.scene.scene_id = file_.scenario_id;
    }

    const std::string& track_id = Value(kTrackId);
    auto [it, inserted] = agent_of_track_.try_emplace(track_id, file_.scene.agents.size());
    if (inserted) {
      AgentInput agent;
      agent.track_id = track_id;
      agent.object_type = *type;
      agent.role = RoleFor(agent.track_id, category);
      agent.history.resize(kHistorySteps);
      file_.scene.agents.push_back(std::move(agent));
      file_.futures.emplace_back(kFutureSteps);
      file_.object_categories.push_back(category);
    }
    const size_t agent = it->second;
    AgentState& slot = timestep < kHistorySteps ? file_.scene.agents[agent].history[timestep]
                                                : file_.futures[agent][timestep - kHistorySteps];
    if (slot.valid) {
      return RowError(kTimestep,
                      absl::StrCat("second row for track ", track_id, " at time step ", timestep));
    }
    slot = state;
    return absl::OkStatus();
  }

  const std::string& name_;
  bool has_header_ = false;
  absl::Span<const std::string> fields_;  // of the row being read
  int line_ = 0;
  std::array<int, kNumColumns> column_index_{};
  size_t needed_fields_ = 0;
  ScenarioFile file_;
  std::unordered_map<std::string, size_t> agent_of_track_;
};

}  // namespace

absl::StatusOr<ScenarioFile> ParseScenarioCsv(absl::string_view text, const std::string& name) {
  ScenarioBuilder builder(name);
  HIVT_RETURN_IF_ERROR(ParseCsv(text, name, [&](absl::Span<const std::string> fields, int line) {
    return builder.AddRow(fields, line);
  }));
  return std::move(builder).Finish();
}

absl::StatusOr<ScenarioFile> ReadScenarioCsv(const std::filesystem::path& path) {
  HIVT_ASSIGN_OR_RETURN(const std::string text, ReadCsvFile(path));
  return ParseScenarioCsv(text, path.string());
}

}  // namespace hivt::scene

#include "scene/scenario_csv.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <fstream>
#include <iterator>
#include <unordered_map>
#include <utility>
#include <vector>

#include <absl/strings/str_cat.h>
#include <csv.h>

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

// Correctly rounded decimal conversion (preprocessing.md section 0).
template <typename T>
bool ParseNumber(const std::string& text, T* out) {
  const char* end = text.data() + text.size();
  auto [ptr, ec] = std::from_chars(text.data(), end, *out);
  return ec == std::errc() && ptr == end && ptr != text.data();
}

std::optional<double> ParseOptionalDouble(const std::string& text, bool* ok) {
  *ok = true;
  if (text.empty()) return std::nullopt;
  double value = 0.0;
  *ok = ParseNumber(text, &value);
  return value;
}

AgentRole RoleFor(const std::string& track_id, int category) {
  if (category == 3) return AgentRole::kFocal;
  if (category == 2) return AgentRole::kScored;
  if (track_id == "AV") return AgentRole::kAv;
  return AgentRole::kOther;
}

// Receives libcsv's fields and row ends: the header row maps the columns, every later row becomes
// one agent state. The first error stops the reading of rows; libcsv's own (unbalanced quotes)
// is reported by Parse.
class ScenarioBuilder {
 public:
  explicit ScenarioBuilder(const std::string& name) : name_(name) {}

  static void OnField(void* text, size_t size, void* self) {
    static_cast<ScenarioBuilder*>(self)->AddField(text == nullptr ? "" : static_cast<char*>(text),
                                                  size);
  }
  static void OnRowEnd(int /*terminator*/, void* self) {
    static_cast<ScenarioBuilder*>(self)->EndRow();
  }

  const absl::Status& status() const { return status_; }
  int line() const { return line_; }
  absl::StatusOr<ScenarioFile> Finish() && {
    if (!status_.ok()) return status_;
    if (line_ == 1) return absl::InvalidArgumentError(absl::StrCat(name_, ": no header"));
    if (file_.scene.agents.empty()) {
      return absl::InvalidArgumentError(absl::StrCat(name_, ": no rows"));
    }
    return std::move(file_);
  }

 private:
  void AddField(const char* text, size_t size) {
    if (!status_.ok()) return;
    // The strings keep their capacity from row to row: no allocation per field once warm.
    if (num_fields_ == fields_.size()) fields_.emplace_back();
    fields_[num_fields_++].assign(text, size);
  }

  void EndRow() {
    if (!status_.ok()) return;
    status_ = line_ == 1 ? ReadHeader() : AddRow();
    ++line_;
    num_fields_ = 0;
  }

  absl::Status ReadHeader() {
    column_index_.fill(-1);
    for (size_t i = 0; i < num_fields_; ++i) {
      for (int column = 0; column < kNumColumns; ++column) {
        if (fields_[i] != kColumnNames[column]) continue;
        if (column_index_[column] >= 0) {
          return absl::InvalidArgumentError(
              absl::StrCat(name_, ":1: column ", kColumnNames[column], " appears twice"));
        }
        column_index_[column] = static_cast<int>(i);
      }
    }
    for (int column = 0; column < kNumColumns; ++column) {
      if (column_index_[column] < 0) {
        return absl::InvalidArgumentError(
            absl::StrCat(name_, ":1: missing column ", kColumnNames[column]));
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

  absl::Status AddRow() {
    if (num_fields_ < needed_fields_) {
      return absl::InvalidArgumentError(absl::StrCat(name_, ":", line_, ": ", num_fields_,
                                                     " fields, the header needs ", needed_fields_));
    }
    int timestep = 0;
    if (!ParseNumber(Value(kTimestep), &timestep) || timestep < 0 || timestep >= kTotalSteps) {
      return RowError(kTimestep, absl::StrCat("expected an integer 0-", kTotalSteps - 1, ", got '",
                                              Value(kTimestep), "'"));
    }
    int category = 0;
    if (!ParseNumber(Value(kObjectCategory), &category) || category < 0 || category > 3) {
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
      if (!ParseNumber(Value(column), out)) {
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
      std::optional<City> city = CityFromCodeOrName(Value(kCity));
      if (!city) return RowError(kCity, absl::StrCat("unknown city '", Value(kCity), "'"));
      file_.scene.city = *city;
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
  absl::Status status_;
  int line_ = 1;  // of the row being read; rows are lines unless a quoted field holds a newline
  std::vector<std::string> fields_;
  size_t num_fields_ = 0;
  std::array<int, kNumColumns> column_index_{};
  size_t needed_fields_ = 0;
  ScenarioFile file_;
  std::unordered_map<std::string, size_t> agent_of_track_;
};

// libcsv's parser state, freed on every path.
class CsvParser {
 public:
  CsvParser() : ok_(csv_init(&parser_, CSV_STRICT | CSV_STRICT_FINI | CSV_APPEND_NULL) == 0) {}
  ~CsvParser() { csv_free(&parser_); }
  CsvParser(const CsvParser&) = delete;
  CsvParser& operator=(const CsvParser&) = delete;

  bool ok() const { return ok_; }
  csv_parser* get() { return &parser_; }

 private:
  csv_parser parser_{};
  bool ok_;
};

}  // namespace

absl::StatusOr<ScenarioFile> ParseScenarioCsv(absl::string_view text, const std::string& name) {
  CsvParser parser;
  if (!parser.ok()) return absl::ResourceExhaustedError("cannot allocate a CSV parser");
  ScenarioBuilder builder(name);
  // In slices, so that the first bad row ends the reading instead of the end of the text.
  constexpr size_t kSlice = 64 * 1024;
  for (size_t at = 0; at < text.size() && builder.status().ok(); at += kSlice) {
    const size_t size = std::min(kSlice, text.size() - at);
    if (csv_parse(parser.get(), text.data() + at, size, &ScenarioBuilder::OnField,
                  &ScenarioBuilder::OnRowEnd, &builder) != size) {
      return absl::InvalidArgumentError(
          absl::StrCat(name, ":", builder.line(), ": ", csv_strerror(csv_error(parser.get()))));
    }
  }
  if (builder.status().ok() && csv_fini(parser.get(), &ScenarioBuilder::OnField,
                                        &ScenarioBuilder::OnRowEnd, &builder) != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ":", builder.line(), ": ", csv_strerror(csv_error(parser.get()))));
  }
  return std::move(builder).Finish();
}

absl::StatusOr<ScenarioFile> ReadScenarioCsv(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(path.string(), ": cannot open"));
  const std::string text(std::istreambuf_iterator<char>(in), {});
  if (in.bad()) return absl::NotFoundError(absl::StrCat(path.string(), ": read failed"));
  return ParseScenarioCsv(text, path.string());
}

}  // namespace hivt::scene

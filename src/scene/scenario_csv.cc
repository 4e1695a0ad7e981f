#include "scene/scenario_csv.h"

#include <charconv>
#include <fstream>
#include <unordered_map>

#define CSV_IO_NO_THREAD
#include <absl/strings/str_cat.h>
#include <libfccp/csv.h>

namespace hivt::scene {
namespace {

constexpr int kTotalSteps = kHistorySteps + kFutureSteps;

// A parse failure at a row; turned into a Status naming file, line and column.
struct RowError {
  std::string column;
  std::string what;
};

// Correctly rounded decimal conversion (preprocessing.md section 0).
template <typename T>
bool ParseNumber(const char* text, T* out) {
  const char* end = text + std::char_traits<char>::length(text);
  auto [ptr, ec] = std::from_chars(text, end, *out);
  return ec == std::errc() && ptr == end && ptr != text;
}

std::optional<double> ParseOptionalDouble(const char* text, bool* ok) {
  *ok = true;
  if (*text == '\0') return std::nullopt;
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

}  // namespace

absl::StatusOr<ScenarioFile> ReadScenarioCsv(const std::filesystem::path& path) {
  std::ifstream probe(path);
  if (!probe) return absl::NotFoundError(absl::StrCat(path.string(), ": cannot open"));
  probe.close();

  ScenarioFile file;
  std::unordered_map<std::string, size_t> agent_of_track;
  try {
    io::CSVReader<12, io::trim_chars<' ', '\t'>, io::double_quote_escape<',', '"'>> reader(
        path.string());
    reader.read_header(io::ignore_extra_column, "track_id", "object_type", "object_category",
                       "timestep", "position_x", "position_y", "heading", "velocity_x",
                       "velocity_y", "scenario_id", "focal_track_id", "city");
    char* track_id = nullptr;
    char* object_type = nullptr;
    char* category_text = nullptr;
    char* timestep_text = nullptr;
    char* x_text = nullptr;
    char* y_text = nullptr;
    char* heading_text = nullptr;
    char* vx_text = nullptr;
    char* vy_text = nullptr;
    char* scenario_id = nullptr;
    char* focal_track_id = nullptr;
    char* city_text = nullptr;
    while (reader.read_row(track_id, object_type, category_text, timestep_text, x_text, y_text,
                           heading_text, vx_text, vy_text, scenario_id, focal_track_id,
                           city_text)) {
      auto row_error = [&](absl::string_view column, absl::string_view what) {
        return absl::InvalidArgumentError(absl::StrCat(path.string(), ":", reader.get_file_line(),
                                                       ": column ", column, ": ", what));
      };
      int timestep = 0;
      if (!ParseNumber(timestep_text, &timestep) || timestep < 0 || timestep >= kTotalSteps) {
        return row_error("timestep", absl::StrCat("expected an integer 0-", kTotalSteps - 1,
                                                  ", got '", timestep_text, "'"));
      }
      int category = 0;
      if (!ParseNumber(category_text, &category) || category < 0 || category > 3) {
        return row_error("object_category",
                         absl::StrCat("expected 0-3, got '", category_text, "'"));
      }
      std::optional<ObjectType> type = ObjectTypeFromName(object_type);
      if (!type) return row_error("object_type", absl::StrCat("unknown type '", object_type, "'"));
      AgentState state;
      state.valid = true;
      if (!ParseNumber(x_text, &state.x_m)) {
        return row_error("position_x", absl::StrCat("not a number: '", x_text, "'"));
      }
      if (!ParseNumber(y_text, &state.y_m)) {
        return row_error("position_y", absl::StrCat("not a number: '", y_text, "'"));
      }
      bool ok = true;
      state.heading_rad = ParseOptionalDouble(heading_text, &ok);
      if (!ok) return row_error("heading", absl::StrCat("not a number: '", heading_text, "'"));
      state.velocity_x_mps = ParseOptionalDouble(vx_text, &ok);
      if (!ok) return row_error("velocity_x", absl::StrCat("not a number: '", vx_text, "'"));
      state.velocity_y_mps = ParseOptionalDouble(vy_text, &ok);
      if (!ok) return row_error("velocity_y", absl::StrCat("not a number: '", vy_text, "'"));

      if (file.scenario_id.empty()) {
        file.scenario_id = scenario_id;
        file.focal_track_id = focal_track_id;
        std::optional<City> city = CityFromCodeOrName(city_text);
        if (!city) return row_error("city", absl::StrCat("unknown city '", city_text, "'"));
        file.scene.city = *city;
        file.scene.scene_id = file.scenario_id;
      }

      auto [it, inserted] = agent_of_track.try_emplace(track_id, file.scene.agents.size());
      if (inserted) {
        AgentInput agent;
        agent.track_id = track_id;
        agent.object_type = *type;
        agent.role = RoleFor(agent.track_id, category);
        agent.history.resize(kHistorySteps);
        file.scene.agents.push_back(std::move(agent));
        file.futures.emplace_back(kFutureSteps);
        file.object_categories.push_back(category);
      }
      const size_t agent = it->second;
      AgentState& slot = timestep < kHistorySteps ? file.scene.agents[agent].history[timestep]
                                                  : file.futures[agent][timestep - kHistorySteps];
      if (slot.valid) {
        return row_error("timestep", absl::StrCat("second row for track ", track_id,
                                                  " at time step ", timestep));
      }
      slot = state;
    }
  } catch (const io::error::base& error) {
    return absl::InvalidArgumentError(error.what());
  }
  if (file.scene.agents.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(path.string(), ": no rows"));
  }
  return file;
}

}  // namespace hivt::scene

// Compares two directories in the reference formats (fixtures/preprocess/README.md,
// fixtures/osm/README.md) with the tolerances of those READMEs, including the near-threshold
// exemptions that either side's meta.json lists, and reports the worst difference per file and
// column.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <absl/status/statusor.h>

namespace hivt::inspect {

struct CompareOptions {
  // OSM lanes: the receptive field the files were selected with. Expected rows at or beyond it
  // are ignored (so a 100 m run compares against the 125 m fixture), and a row present on one side
  // only is exempt when its min_agent_dist is within 1e-4 m of it (fixtures/osm README).
  double osm_radius_m = 125.0;
};

// One compared column of one file.
struct ColumnResult {
  std::string file;
  std::string column;
  std::string tolerance;  // as the README states it: "1e-4 m", "exact", "1e-6 rad", ...
  bool numeric = false;   // worst is a difference; otherwise worst is the mismatch count
  double worst = 0.0;     // largest |expected - actual| (numeric columns)
  int64_t compared = 0;   // cells (or rows) compared
  int64_t mismatches = 0;
  int64_t exempt = 0;         // cells whose difference the near-threshold lists allow
  std::string first_problem;  // where the first mismatch is, with both values
};

struct CompareReport {
  std::string kind;  // "preprocess" or "osm"
  std::vector<ColumnResult> columns;
  std::vector<std::string> notes;  // files not compared and why
  bool ok() const;
  int64_t num_mismatches() const;
};

// Fails (INVALID_ARGUMENT / NOT_FOUND naming file, line and column) when an input cannot be read:
// a missing file or directory, a missing column, a cell that is not a number. A readable pair of
// directories that differs beyond tolerance gives a report with ok() false.
absl::StatusOr<CompareReport> CompareDirectories(const std::filesystem::path& expected,
                                                 const std::filesystem::path& actual,
                                                 const CompareOptions& options = {});

// The report as a table (one line per column, then PASS or FAIL), or as JSON.
std::string FormatReport(const CompareReport& report);
std::string FormatReportJson(const CompareReport& report);

}  // namespace hivt::inspect

// CSV through libcsv: RFC 4180 quoting, CRLF or LF line ends, and spaces and tabs around an
// unquoted field not part of it. ParseCsv streams rows to a handler (large files read once, such
// as scenario.csv); CsvTable keeps a small file's cells as text (the reference formats of
// fixtures/preprocess and fixtures/osm) behind getters whose errors name file, line and column.
#pragma once

#include <charconv>
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <system_error>
#include <vector>

#include <absl/functional/function_ref.h>
#include <absl/status/status.h>
#include <absl/status/statusor.h>
#include <absl/strings/string_view.h>
#include <absl/types/span.h>

namespace hivt {

// One row's fields and its line (1-based: blank lines count, and are no rows; line breaks inside
// quoted fields do not count). A status other than OK stops the parse and is what ParseCsv
// returns.
using CsvRowHandler =
    absl::FunctionRef<absl::Status(absl::Span<const std::string> fields, int line)>;

// Calls `on_row` for every row of `text`; `name` stands for the file in errors: INVALID_ARGUMENT
// "<name>:<line>: <what>" for broken quoting, RESOURCE_EXHAUSTED when libcsv cannot allocate.
absl::Status ParseCsv(absl::string_view text, absl::string_view name, CsvRowHandler on_row);

// The whole of `text` as a number, by std::from_chars (decimal conversion correctly rounded; no
// spaces, no '+'). For cells: CsvTable's typed getters and the scenario reader use it.
template <typename T>
bool ParseCsvNumber(absl::string_view text, T* out) {
  const char* end = text.data() + text.size();
  const auto [ptr, error] = std::from_chars(text.data(), end, *out);
  return error == std::errc() && ptr == end && !text.empty();
}

// A file's bytes, for ParseCsv; NOT_FOUND naming the file when it cannot be read.
absl::StatusOr<std::string> ReadCsvFile(const std::filesystem::path& path);

class CsvTable {
 public:
  // A file with a header row. NOT_FOUND when it cannot be read; INVALID_ARGUMENT for broken
  // quoting, an empty file, a header name given twice or a row whose cell count differs from the
  // header's.
  static absl::StatusOr<CsvTable> Read(const std::filesystem::path& path);
  // The same from a file's text; `name` stands for the file in errors.
  static absl::StatusOr<CsvTable> Parse(absl::string_view text, absl::string_view name);

  const std::string& name() const { return name_; }
  const std::vector<std::string>& header() const { return header_; }
  size_t num_rows() const { return rows_.size(); }
  const std::vector<std::string>& Row(size_t row) const { return rows_.at(row); }
  // Row `row` as column name -> cell.
  std::map<std::string, std::string> NamedRow(size_t row) const;

  // Index of the named column, or -1.
  int Column(absl::string_view name) const;
  // OK when every named column is present; otherwise names the file and the first missing column.
  absl::Status RequireColumns(absl::Span<const std::string> names) const;

  // Cells of row `row` (0-based data row). The column must exist (checked by RequireColumns).
  const std::string& Text(size_t row, absl::string_view column) const;
  // INVALID_ARGUMENT naming the cell (Where) when it is not a finite number / an integer.
  absl::StatusOr<double> Double(size_t row, absl::string_view column) const;
  absl::StatusOr<int64_t> Int(size_t row, absl::string_view column) const;

  // "<file>:<line>: column <name>" for messages about one cell.
  std::string Where(size_t row, absl::string_view column) const;

 private:
  std::string name_;
  std::vector<std::string> header_;
  std::vector<std::vector<std::string>> rows_;
  std::vector<int> lines_;  // file line of each data row (1-based; the header is line 1)
};

}  // namespace hivt

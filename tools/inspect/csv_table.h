// CsvTable: a small reader for the reference CSV formats (fixtures/preprocess, fixtures/osm). Cells
// stay text; the typed getters fail with "<file>:<line>: column <name>: ..." so bad input names
// the file, row and column.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <absl/status/status.h>
#include <absl/status/statusor.h>

namespace hivt::inspect {

class CsvTable {
 public:
  // Reads a comma-separated file with a header row (no quoting: the reference formats have none).
  // NOT_FOUND when it cannot be opened; INVALID_ARGUMENT for an empty file, a duplicated header
  // name or a row whose cell count differs from the header's.
  static absl::StatusOr<CsvTable> Read(const std::filesystem::path& path);

  const std::filesystem::path& path() const { return path_; }
  const std::vector<std::string>& header() const { return header_; }
  size_t num_rows() const { return rows_.size(); }

  // Index of the named column, or -1.
  int Column(const std::string& name) const;
  // OK when every named column is present; otherwise names the file and the first missing column.
  absl::Status RequireColumns(const std::vector<std::string>& names) const;

  // Cells of row `row` (0-based data row). The column must exist (checked by RequireColumns).
  const std::string& Text(size_t row, const std::string& column) const;
  absl::StatusOr<double> Double(size_t row, const std::string& column) const;
  absl::StatusOr<int64_t> Int(size_t row, const std::string& column) const;

  // "<file>:<line>: column <name>" for messages about one cell.
  std::string Where(size_t row, const std::string& column) const;

 private:
  std::filesystem::path path_;
  std::vector<std::string> header_;
  std::vector<std::vector<std::string>> rows_;
  std::vector<int> lines_;  // file line of each data row (1-based; the header is line 1)
};

}  // namespace hivt::inspect

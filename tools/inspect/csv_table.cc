#include "inspect/csv_table.h"

#include <charconv>
#include <cmath>
#include <fstream>
#include <utility>

#include <absl/strings/str_cat.h>
#include <absl/strings/str_split.h>

namespace hivt::inspect {
namespace {

std::vector<std::string> SplitLine(std::string line) {
  if (!line.empty() && line.back() == '\r') line.pop_back();
  return absl::StrSplit(line, ',');
}

}  // namespace

absl::StatusOr<CsvTable> CsvTable::Read(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat(path.string(), ": cannot open"));
  CsvTable table;
  table.path_ = path;
  std::string line;
  if (!std::getline(in, line)) {
    return absl::InvalidArgumentError(absl::StrCat(path.string(), ":1: empty file, no header"));
  }
  table.header_ = SplitLine(line);
  for (size_t c = 0; c < table.header_.size(); ++c) {
    for (size_t d = 0; d < c; ++d) {
      if (table.header_[c] == table.header_[d]) {
        return absl::InvalidArgumentError(
            absl::StrCat(path.string(), ":1: column ", table.header_[c], ": appears twice"));
      }
    }
  }
  int line_number = 1;
  while (std::getline(in, line)) {
    ++line_number;
    if (line.empty() || line == "\r") continue;
    std::vector<std::string> cells = SplitLine(line);
    if (cells.size() != table.header_.size()) {
      return absl::InvalidArgumentError(absl::StrCat(path.string(), ":", line_number, ": ",
                                                     cells.size(), " cells; the header has ",
                                                     table.header_.size()));
    }
    table.rows_.push_back(std::move(cells));
    table.lines_.push_back(line_number);
  }
  return table;
}

int CsvTable::Column(const std::string& name) const {
  for (size_t c = 0; c < header_.size(); ++c) {
    if (header_[c] == name) return static_cast<int>(c);
  }
  return -1;
}

absl::Status CsvTable::RequireColumns(const std::vector<std::string>& names) const {
  for (const std::string& name : names) {
    if (Column(name) < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(path_.string(), ":1: column ", name, ": missing from the header"));
    }
  }
  return absl::OkStatus();
}

const std::string& CsvTable::Text(size_t row, const std::string& column) const {
  return rows_.at(row).at(static_cast<size_t>(Column(column)));
}

std::string CsvTable::Where(size_t row, const std::string& column) const {
  return absl::StrCat(path_.string(), ":", row < lines_.size() ? lines_[row] : 0, ": column ",
                      column);
}

absl::StatusOr<double> CsvTable::Double(size_t row, const std::string& column) const {
  const std::string& text = Text(row, column);
  double value = 0.0;
  const char* end = text.data() + text.size();
  auto [ptr, ec] = std::from_chars(text.data(), end, value);
  if (ec != std::errc() || ptr != end || text.empty() || !std::isfinite(value)) {
    return absl::InvalidArgumentError(
        absl::StrCat(Where(row, column), ": '", text, "' is not a finite number"));
  }
  return value;
}

absl::StatusOr<int64_t> CsvTable::Int(size_t row, const std::string& column) const {
  const std::string& text = Text(row, column);
  int64_t value = 0;
  const char* end = text.data() + text.size();
  auto [ptr, ec] = std::from_chars(text.data(), end, value);
  if (ec != std::errc() || ptr != end || text.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(Where(row, column), ": '", text, "' is not an integer"));
  }
  return value;
}

}  // namespace hivt::inspect

#include "common/csv.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <utility>

#include <absl/strings/str_cat.h>
#include <csv.h>

#include "common/status_macros.h"

namespace hivt {
namespace {

// libcsv's parser state, freed on every path.
class CsvParser {
 public:
  // CSV_REPALL_NL reports blank lines as empty rows, so that rows know their line.
  CsvParser()
      : ok_(csv_init(&parser_, CSV_STRICT | CSV_STRICT_FINI | CSV_APPEND_NULL | CSV_REPALL_NL) ==
            0) {}
  ~CsvParser() { csv_free(&parser_); }
  CsvParser(const CsvParser&) = delete;
  CsvParser& operator=(const CsvParser&) = delete;

  bool ok() const { return ok_; }
  csv_parser* get() { return &parser_; }

 private:
  csv_parser parser_{};
  bool ok_;
};

// Receives libcsv's fields and row ends and hands each row on; the first error stops the rows.
class RowCollector {
 public:
  explicit RowCollector(CsvRowHandler on_row) : on_row_(on_row) {}

  static void OnField(void* text, size_t size, void* self) {
    static_cast<RowCollector*>(self)->AddField(text == nullptr ? "" : static_cast<char*>(text),
                                               size);
  }
  static void OnRowEnd(int terminator, void* self) {
    static_cast<RowCollector*>(self)->EndRow(terminator);
  }

  const absl::Status& status() const { return status_; }
  int line() const { return line_; }

 private:
  void AddField(const char* text, size_t size) {
    if (!status_.ok()) return;
    // The strings keep their capacity from row to row: no allocation per field once warm.
    if (num_fields_ == fields_.size()) fields_.emplace_back();
    fields_[num_fields_++].assign(text, size);
  }

  // `terminator` is the character that ended the row: '\n', '\r' (of "\r\n", whose '\n' then
  // comes as an empty row), or -1 at the end of the text.
  void EndRow(int terminator) {
    if (status_.ok() && num_fields_ > 0) {
      status_ = on_row_(absl::MakeConstSpan(fields_.data(), num_fields_), line_);
    }
    num_fields_ = 0;
    if (terminator == '\n') ++line_;
  }

  CsvRowHandler on_row_;
  absl::Status status_;
  int line_ = 1;  // of the row being read, counting unquoted line ends
  std::vector<std::string> fields_;
  size_t num_fields_ = 0;
};

absl::Status ParseError(absl::string_view name, int line, csv_parser* parser) {
  return absl::InvalidArgumentError(
      absl::StrCat(name, ":", line, ": ", csv_strerror(csv_error(parser))));
}

}  // namespace

absl::Status ParseCsv(absl::string_view text, absl::string_view name, CsvRowHandler on_row) {
  CsvParser parser;
  if (!parser.ok()) return absl::ResourceExhaustedError("cannot allocate a CSV parser");
  RowCollector rows(on_row);
  // In slices, so that the first bad row ends the reading instead of the end of the text.
  constexpr size_t kSlice = 64 * 1024;
  for (size_t at = 0; at < text.size() && rows.status().ok(); at += kSlice) {
    const size_t size = std::min(kSlice, text.size() - at);
    if (csv_parse(parser.get(), text.data() + at, size, &RowCollector::OnField,
                  &RowCollector::OnRowEnd, &rows) != size) {
      return ParseError(name, rows.line(), parser.get());
    }
  }
  HIVT_RETURN_IF_ERROR(rows.status());
  if (csv_fini(parser.get(), &RowCollector::OnField, &RowCollector::OnRowEnd, &rows) != 0) {
    return ParseError(name, rows.line(), parser.get());
  }
  return rows.status();
}

absl::StatusOr<std::string> ReadCsvFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(path.string(), ": cannot open"));
  std::string text(std::istreambuf_iterator<char>(in), {});
  if (in.bad()) return absl::NotFoundError(absl::StrCat(path.string(), ": read failed"));
  return text;
}

absl::StatusOr<CsvTable> CsvTable::Read(const std::filesystem::path& path) {
  HIVT_ASSIGN_OR_RETURN(const std::string text, ReadCsvFile(path));
  return Parse(text, path.string());
}

absl::StatusOr<CsvTable> CsvTable::Parse(absl::string_view text, absl::string_view name) {
  CsvTable table;
  table.name_ = std::string(name);
  bool has_header = false;
  HIVT_RETURN_IF_ERROR(
      ParseCsv(text, name, [&](absl::Span<const std::string> fields, int line) -> absl::Status {
        if (!has_header) {
          has_header = true;
          table.header_.assign(fields.begin(), fields.end());
          for (size_t c = 0; c < fields.size(); ++c) {
            if (std::find(fields.begin(), fields.begin() + c, fields[c]) != fields.begin() + c) {
              return absl::InvalidArgumentError(
                  absl::StrCat(name, ":", line, ": column ", fields[c], ": appears twice"));
            }
          }
          return absl::OkStatus();
        }
        if (fields.size() != table.header_.size()) {
          return absl::InvalidArgumentError(absl::StrCat(name, ":", line, ": ", fields.size(),
                                                         " cells; the header has ",
                                                         table.header_.size()));
        }
        table.rows_.emplace_back(fields.begin(), fields.end());
        table.lines_.push_back(line);
        return absl::OkStatus();
      }));
  if (!has_header) {
    return absl::InvalidArgumentError(absl::StrCat(name, ":1: empty file, no header"));
  }
  return table;
}

int CsvTable::Column(absl::string_view name) const {
  const auto it = std::find(header_.begin(), header_.end(), name);
  return it == header_.end() ? -1 : static_cast<int>(it - header_.begin());
}

absl::Status CsvTable::RequireColumns(absl::Span<const std::string> names) const {
  for (const std::string& name : names) {
    if (Column(name) < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(name_, ":1: column ", name, ": missing from the header"));
    }
  }
  return absl::OkStatus();
}

std::map<std::string, std::string> CsvTable::NamedRow(size_t row) const {
  std::map<std::string, std::string> named;
  for (size_t c = 0; c < header_.size(); ++c) named.emplace(header_[c], rows_.at(row)[c]);
  return named;
}

const std::string& CsvTable::Text(size_t row, absl::string_view column) const {
  return rows_.at(row).at(static_cast<size_t>(Column(column)));
}

std::string CsvTable::Where(size_t row, absl::string_view column) const {
  return absl::StrCat(name_, ":", row < lines_.size() ? lines_[row] : 0, ": column ", column);
}

absl::StatusOr<double> CsvTable::Double(size_t row, absl::string_view column) const {
  const std::string& text = Text(row, column);
  double value = 0.0;
  if (!ParseCsvNumber(text, &value) || !std::isfinite(value)) {
    return absl::InvalidArgumentError(
        absl::StrCat(Where(row, column), ": '", text, "' is not a finite number"));
  }
  return value;
}

absl::StatusOr<int64_t> CsvTable::Int(size_t row, absl::string_view column) const {
  const std::string& text = Text(row, column);
  int64_t value = 0;
  if (!ParseCsvNumber(text, &value)) {
    return absl::InvalidArgumentError(
        absl::StrCat(Where(row, column), ": '", text, "' is not an integer"));
  }
  return value;
}

}  // namespace hivt

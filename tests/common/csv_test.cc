// Tests for common/csv: rows and their lines through libcsv (quoting, CRLF, blank lines, spaces),
// errors that name the file and line, a handler that stops the parse, and CsvTable's header,
// cell-count and typed-cell checks.
#include "common/csv.h"

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace hivt {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

struct Row {
  std::vector<std::string> fields;
  int line = 0;
  bool operator==(const Row& other) const { return fields == other.fields && line == other.line; }
};

std::vector<Row> Rows(absl::string_view text) {
  std::vector<Row> rows;
  const absl::Status status =
      ParseCsv(text, "t.csv", [&](absl::Span<const std::string> fields, int line) {
        rows.push_back({{fields.begin(), fields.end()}, line});
        return absl::OkStatus();
      });
  EXPECT_TRUE(status.ok()) << status;
  return rows;
}

TEST(CsvTest, RowsKnowTheirLineAcrossBlankLinesAndCrlf) {
  EXPECT_THAT(Rows("a,b\n\nc,d\n"), ElementsAre(Row{{"a", "b"}, 1}, Row{{"c", "d"}, 3}));
  EXPECT_THAT(Rows("a,b\r\n\r\nc,d"), ElementsAre(Row{{"a", "b"}, 1}, Row{{"c", "d"}, 3}));
}

TEST(CsvTest, QuotedFieldsKeepCommasQuotesAndEmptyCellsAndSpacesAroundFieldsGo) {
  EXPECT_THAT(Rows("\"x,y\",\"say \"\"hi\"\"\",,\n a , b \n"),
              ElementsAre(Row{{"x,y", "say \"hi\"", "", ""}, 1}, Row{{"a", "b"}, 2}));
}

TEST(CsvTest, BrokenQuotingNamesTheFileAndLine) {
  const absl::Status status =
      ParseCsv("a,b\nc,\"d\n", "t.csv", [](auto, int) { return absl::OkStatus(); });
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(status.message()), HasSubstr("t.csv:2: "));
}

TEST(CsvTest, TheHandlersErrorStopsTheParse) {
  int rows = 0;
  const absl::Status status = ParseCsv("a\nb\nc\n", "t.csv", [&](auto, int line) {
    ++rows;
    return line == 2 ? absl::InvalidArgumentError("stop") : absl::OkStatus();
  });
  EXPECT_EQ(status, absl::InvalidArgumentError("stop"));
  EXPECT_EQ(rows, 2);
}

TEST(CsvTableTest, ReadsCellsByColumnName) {
  absl::StatusOr<CsvTable> table = CsvTable::Parse("id,x,name\n7,1.5,a\n\n-3,2e-3,\"b,c\"\n", "t");
  ASSERT_TRUE(table.ok()) << table.status();
  EXPECT_THAT(table->header(), ElementsAre("id", "x", "name"));
  ASSERT_EQ(table->num_rows(), 2u);
  EXPECT_EQ(*table->Int(1, "id"), -3);
  EXPECT_DOUBLE_EQ(*table->Double(1, "x"), 2e-3);
  EXPECT_EQ(table->Text(1, "name"), "b,c");
  EXPECT_EQ(table->Column("missing"), -1);
  EXPECT_EQ(table->NamedRow(0).at("name"), "a");
  EXPECT_EQ(table->Where(1, "x"), "t:4: column x");
}

TEST(CsvTableTest, TypedCellsThatDoNotParseNameFileLineAndColumn) {
  absl::StatusOr<CsvTable> table = CsvTable::Parse("n,v\n1.5,nan\n", "t");
  ASSERT_TRUE(table.ok()) << table.status();
  EXPECT_EQ(table->Int(0, "n").status(),
            absl::InvalidArgumentError("t:2: column n: '1.5' is not an integer"));
  EXPECT_EQ(table->Double(0, "v").status(),
            absl::InvalidArgumentError("t:2: column v: 'nan' is not a finite number"));
  EXPECT_EQ(table->RequireColumns({"n", "w"}),
            absl::InvalidArgumentError("t:1: column w: missing from the header"));
}

TEST(CsvTableTest, RefusesAnEmptyFileARepeatedHeaderAndARaggedRow) {
  EXPECT_EQ(CsvTable::Parse("", "t").status(),
            absl::InvalidArgumentError("t:1: empty file, no header"));
  EXPECT_EQ(CsvTable::Parse("a,b,a\n", "t").status(),
            absl::InvalidArgumentError("t:1: column a: appears twice"));
  EXPECT_EQ(CsvTable::Parse("a,b\n1,2\n3\n", "t").status(),
            absl::InvalidArgumentError("t:3: 1 cells; the header has 2"));
}

TEST(CsvTableTest, AFileThatCannotBeOpenedIsNotFound) {
  const absl::StatusOr<CsvTable> table = CsvTable::Read("/nonexistent/t.csv");
  EXPECT_EQ(table.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(table.status().message()), HasSubstr("/nonexistent/t.csv"));
}

}  // namespace
}  // namespace hivt

// MGRS parsing: letters to a UTM-north cell, the band resolving the 2,000 km row cycle.
#include "geo/mgrs.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <memory>
#include <string>

#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>

#include "geo/utm_frame.h"

namespace hivt::geo {
namespace {

constexpr std::string_view kBands = "CDEFGHJKLMNPQRSTUVWX";  // 8 degrees each from 80 S; X: 12
constexpr std::string_view kRows = "ABCDEFGHJKLMNPQRSTUV";   // 100 km each, repeating every 2,000
// Column letters by zone % 6 (set 1 and 4, 2 and 5, 3 and 6 share one); eastings 100-800 km.
constexpr std::string_view kColumns[3] = {"ABCDEFGH", "JKLMNPQR", "STUVWXYZ"};
constexpr double kSquareM = 100'000.0;
constexpr double kRowCycleM = 2'000'000.0;
constexpr size_t kMaxDigitsPerAxis = 5;
constexpr double kHalfZoneDeg = 3.0;

absl::Status Malformed(std::string_view mgrs, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat("MGRS \"", std::string(mgrs), "\": ", what));
}

// Where a latitude band lies in a zone's grid: the envelope of its four corners and of its
// parallels' points on the central meridian (parallels bow poleward away from it, so the extreme
// northings are at the meridian or the zone's edge, the widest eastings at the edge nearest the
// equator).
struct BandExtent {
  double min_easting_m = 0.0;
  double max_easting_m = 0.0;
  double min_northing_m = 0.0;
  double max_northing_m = 0.0;
};

absl::StatusOr<BandExtent> ExtentOfBand(CityFrame& grid, double south_deg, double north_deg) {
  const double central_meridian_deg = -183.0 + 6.0 * grid.Params().utm_zone;
  const LonLat corners[4] = {{central_meridian_deg, south_deg},
                             {central_meridian_deg + kHalfZoneDeg, south_deg},
                             {central_meridian_deg, north_deg},
                             {central_meridian_deg + kHalfZoneDeg, north_deg}};
  CityPoint utm[4];
  if (absl::Status status = grid.ToCity(corners, absl::MakeSpan(utm)); !status.ok()) return status;
  BandExtent extent;
  extent.max_easting_m = std::max(utm[1].x_m, utm[3].x_m);
  extent.min_easting_m = 2.0 * utm[0].x_m - extent.max_easting_m;  // symmetric about the meridian
  extent.min_northing_m = std::min({utm[0].y_m, utm[1].y_m, utm[2].y_m, utm[3].y_m});
  extent.max_northing_m = std::max({utm[0].y_m, utm[1].y_m, utm[2].y_m, utm[3].y_m});
  return extent;
}

// Whether [start, start + size) meets [min, max].
bool Overlaps(double start, double size, double min, double max) {
  return start + size > min && start < max;
}

struct ParsedReference {
  int zone = 0;
  size_t band = 0;    // index in kBands
  size_t column = 0;  // index in the zone's column set
  size_t row = 0;     // index in kRows
  std::string digits;
};

absl::StatusOr<ParsedReference> Parse(std::string_view mgrs) {
  std::string text;
  for (const char c : mgrs) {
    if (std::isspace(static_cast<unsigned char>(c)) == 0) {
      text.push_back(static_cast<char>(std::toupper(static_cast<unsigned char>(c))));
    }
  }
  ParsedReference parsed;
  size_t zone_digits = 0;
  while (zone_digits < text.size() && std::isdigit(static_cast<unsigned char>(text[zone_digits]))) {
    parsed.zone = parsed.zone * 10 + (text[zone_digits] - '0');
    ++zone_digits;
  }
  if (zone_digits == 0 || zone_digits > 2 || parsed.zone < 1 || parsed.zone > 60) {
    return Malformed(mgrs, "bad zone: expected 1-60 first (as in \"54SVE\")");
  }
  if (text.size() < zone_digits + 3) {
    return Malformed(mgrs,
                     "too short: expected a band letter and two square letters after the "
                     "zone (as in \"54SVE\")");
  }
  const char band = text[zone_digits];
  parsed.band = kBands.find(band);
  if (parsed.band == std::string_view::npos) {
    return Malformed(mgrs, absl::StrCat("bad latitude band '", std::string(1, band),
                                        "': expected C-X without I and O"));
  }
  const std::string_view columns = kColumns[(parsed.zone - 1) % 3];
  const char column = text[zone_digits + 1];
  parsed.column = columns.find(column);
  if (parsed.column == std::string_view::npos) {
    return Malformed(mgrs, absl::StrCat("bad 100 km square column letter '", std::string(1, column),
                                        "': zone ", parsed.zone, " uses ", std::string(columns)));
  }
  const char row = text[zone_digits + 2];
  parsed.row = kRows.find(row);
  if (parsed.row == std::string_view::npos) {
    return Malformed(mgrs, absl::StrCat("bad 100 km square row letter '", std::string(1, row),
                                        "': expected A-V without I and O"));
  }
  parsed.digits = text.substr(zone_digits + 3);
  if (!std::all_of(parsed.digits.begin(), parsed.digits.end(),
                   [](char c) { return std::isdigit(static_cast<unsigned char>(c)) != 0; })) {
    return Malformed(mgrs, absl::StrCat("\"", parsed.digits,
                                        "\" after the square letters: expected only digits"));
  }
  if (parsed.digits.size() % 2 != 0) {
    return Malformed(mgrs, absl::StrCat("odd digit count ", parsed.digits.size(),
                                        ": easting and northing take as many digits each"));
  }
  if (parsed.digits.size() > 2 * kMaxDigitsPerAxis) {
    return Malformed(mgrs, absl::StrCat(parsed.digits.size(), " digits: at most ",
                                        kMaxDigitsPerAxis, " each for easting and northing"));
  }
  return parsed;
}

}  // namespace

absl::StatusOr<MgrsCell> MgrsToUtm(std::string_view mgrs) {
  absl::StatusOr<ParsedReference> parsed = Parse(mgrs);
  if (!parsed.ok()) return parsed.status();
  const char band = kBands[parsed->band];
  const double south_deg = -80.0 + 8.0 * static_cast<double>(parsed->band);
  const double north_deg = band == 'X' ? 84.0 : south_deg + 8.0;
  absl::StatusOr<std::unique_ptr<CityFrame>> grid = CreateUtmGrid(parsed->zone);
  if (!grid.ok()) return grid.status();
  absl::StatusOr<BandExtent> extent = ExtentOfBand(**grid, south_deg, north_deg);
  if (!extent.ok()) return extent.status();

  // Rows start at A on the equator in odd zones and at F in even ones; MGRS's southern false
  // northing (10,000 km) is a whole number of cycles, so the rule holds for UTM-north northings.
  const size_t row_offset = parsed->zone % 2 == 0 ? 5 : 0;
  const double row_northing_m =
      static_cast<double>((parsed->row + kRows.size() - row_offset) % kRows.size()) * kSquareM;
  // The lowest northing of that row whose square reaches into the band; a band spans under
  // 1,500 km of northing, so no other cycle can.
  const double cycles =
      std::floor((extent->min_northing_m - kSquareM - row_northing_m) / kRowCycleM) + 1.0;
  const double square_northing_m = row_northing_m + cycles * kRowCycleM;
  const double square_easting_m = static_cast<double>(parsed->column + 1) * kSquareM;

  const size_t digits_per_axis = parsed->digits.size() / 2;
  MgrsCell cell;
  cell.utm_zone = parsed->zone;
  cell.northern_hemisphere = band >= 'N';
  cell.cell_size_m = kSquareM / std::pow(10.0, static_cast<double>(digits_per_axis));
  const double east_in_square =
      digits_per_axis == 0 ? 0.0 : std::stod(parsed->digits.substr(0, digits_per_axis));
  const double north_in_square =
      digits_per_axis == 0 ? 0.0 : std::stod(parsed->digits.substr(digits_per_axis));
  cell.easting_m = square_easting_m + east_in_square * cell.cell_size_m;
  cell.northing_m = square_northing_m + north_in_square * cell.cell_size_m;
  if (!Overlaps(cell.easting_m, cell.cell_size_m, extent->min_easting_m, extent->max_easting_m) ||
      !Overlaps(cell.northing_m, cell.cell_size_m, extent->min_northing_m,
                extent->max_northing_m)) {
    return Malformed(
        mgrs,
        absl::StrFormat("%s (easting %.0f, northing %.0f m) not in band %c of zone %d "
                        "(eastings %.0f..%.0f, northings %.0f..%.0f m)",
                        digits_per_axis == 0 ? "square" : "cell", cell.easting_m, cell.northing_m,
                        band, cell.utm_zone, extent->min_easting_m, extent->max_easting_m,
                        extent->min_northing_m, extent->max_northing_m));
  }
  return cell;
}

absl::StatusOr<LonLat> MgrsToLonLat(std::string_view mgrs) {
  absl::StatusOr<CityFrameParams> frame = MgrsFrame(mgrs);
  if (!frame.ok()) return frame.status();
  return LonLat{frame->origin_lon_deg, frame->origin_lat_deg};
}

absl::StatusOr<CityFrameParams> MgrsFrame(std::string_view mgrs) {
  absl::StatusOr<MgrsCell> cell = MgrsToUtm(mgrs);
  if (!cell.ok()) return cell.status();
  absl::StatusOr<std::unique_ptr<CityFrame>> grid = CreateUtmGrid(cell->utm_zone);
  if (!grid.ok()) return grid.status();
  absl::StatusOr<LonLat> corner = (*grid)->ToWgs84(CityPoint{cell->easting_m, cell->northing_m});
  if (!corner.ok()) return corner.status();
  CityFrameParams params;
  params.code = std::string(mgrs);
  params.origin_lat_deg = corner->lat_deg;
  params.origin_lon_deg = corner->lon_deg;
  params.utm_zone = cell->utm_zone;
  params.origin_easting_m = cell->easting_m;
  params.origin_northing_m = cell->northing_m;
  return params;
}

}  // namespace hivt::geo

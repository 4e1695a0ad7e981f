// MGRS references ("54SVE", "54SVE037737", "4QFJ12345678") to UTM-north grid coordinates and
// WGS84. PROJ does not parse MGRS; Autoware's MGRS projector puts a map's frame at the south-west
// corner of a 100 km square, which MgrsFrame gives as a LOCAL_UTM frame (docs/api.md section 2).
#pragma once

#include <string_view>

#include <absl/status/statusor.h>

#include "geo/city_frame.h"

namespace hivt::geo {

// The cell an MGRS reference names, in its zone's UTM-north grid.
struct MgrsCell {
  int utm_zone = 0;                 // 1-60
  bool northern_hemisphere = true;  // from the latitude band: N-X north, C-M south
  // The cell's south-west corner. The northing is UTM north, without MGRS's 10,000 km false
  // northing south of the equator, so it is negative there (the frames stay UTM north).
  double easting_m = 0.0;
  double northing_m = 0.0;
  // The cell's side: 100 km for a bare square ("54SVE"), 10^(5 - digits per axis) m otherwise.
  double cell_size_m = 0.0;
};

// Parses an MGRS reference: a zone (1-60), a latitude band (C-X without I and O), the 100 km
// square's column and row letters (the standard AA lettering: column sets by zone % 6, rows
// offset by 5 in even zones) and 0-5 digits each of easting and northing. Upper or lower case,
// spaces anywhere. Standard 6-degree zones only (no Norway/Svalbard exceptions). The row letter
// fixes the northing modulo 2,000 km; the band chooses the cycle. InvalidArgument naming the
// reference and what is wrong: bad zone, band, letters, digit count, or a square (or cell) that
// lies outside its band in that zone.
absl::StatusOr<MgrsCell> MgrsToUtm(std::string_view mgrs);

// The WGS84 position of the referenced cell's south-west corner.
absl::StatusOr<LonLat> MgrsToLonLat(std::string_view mgrs);

// The LOCAL_UTM frame of an MGRS origin: the reference's zone minus its cell's south-west corner
// (Autoware's MGRS projector with "54SVE"), origin_lat/lon at that corner, `code` the reference
// as given and `city_name` empty.
absl::StatusOr<CityFrameParams> MgrsFrame(std::string_view mgrs);

}  // namespace hivt::geo

// CityFrame: the Argoverse 2 city frames (UTM zone minus a city origin, metres, x east, y north)
// and WGS84 <-> city-frame conversion through PROJ. The six frames' parameters are compiled in, so
// the server needs neither data/geo nor a proj.db.
#pragma once

#include <memory>
#include <string>
#include <string_view>

#include <absl/status/status.h>
#include <absl/status/statusor.h>
#include <absl/types/span.h>

namespace hivt::geo {

// One UTM-north frame. The six AV2 frames are the values of data/geo/av2_city_frames.json (the
// tests compare them); other regions make theirs with UtmFrameAt or FrameAroundPoint
// (geo/utm_frame.h) or MgrsFrame (geo/mgrs.h).
struct CityFrameParams {
  // AV2 city code ("ATX", "DTW", "MIA", "PAO", "PIT", "WDC"); for any other frame its region name.
  std::string code;
  // As in the scene CSV's city column ("austin", "palo-alto", ...); empty outside AV2.
  std::string city_name;
  double origin_lat_deg = 0.0;
  double origin_lon_deg = 0.0;
  int utm_zone = 0;  // UTM north on WGS84; south of the equator northings are negative
  double origin_easting_m = 0.0;
  double origin_northing_m = 0.0;
};

// Whether two frames are the same grid: zone and origin alike (names aside), so that coordinates
// in one are coordinates in the other bit for bit.
bool SameGrid(const CityFrameParams& a, const CityFrameParams& b);

// The six AV2 frames, ordered by code.
absl::Span<const CityFrameParams> Av2CityFrames();

// The AV2 frame by code ("MIA") or by scene city name ("miami"); NotFound for anything else.
absl::StatusOr<CityFrameParams> FindAv2CityFrame(std::string_view code_or_city_name);

// The PROJ pipeline city frame -> (longitude, latitude) in degrees, spelled as the JSON's
// `pipeline_city_to_lonlat` (numbers in shortest round-trip form).
std::string CityToLonLatPipeline(const CityFrameParams& params);

struct LonLat {
  double lon_deg = 0.0;  // WGS84
  double lat_deg = 0.0;  // WGS84
};

struct CityPoint {
  double x_m = 0.0;  // city frame, east
  double y_m = 0.0;  // city frame, north
};

// How the city frame's UTM grid sits at one point against the local east-north frame (ENU, on
// the ellipsoid). UTM is conformal, so one angle and one scale describe it; PROJ's proj_factors
// calls them meridian_convergence and parallel_scale (= meridional_scale).
struct GridFactors {
  // Grid convergence: the counter-clockwise angle from grid north (the city frame's +y) to true
  // north; positive east of the zone's central meridian in the northern hemisphere, under 0.03
  // rad in the six AV2 cities. A direction's city-frame angle (counter-clockwise from +x) is its
  // ENU angle (counter-clockwise from true east) plus this.
  double convergence_rad = 0.0;
  // Point scale factor: city-frame metres per metre on the ellipsoid (0.9996 on the central
  // meridian, up to about 1.0004 at a zone's edge).
  double scale = 1.0;
};

// Converts between WGS84 and one city frame. Owns one PROJ context and one transformation.
// Creation takes about 0.2 ms (a context and a pipeline), so callers that convert often keep
// their CityFrame.
//
// Thread safety: confined to one thread at a time. A PROJ PJ and its PJ_CONTEXT keep per-call
// state (errno, caches), so concurrent calls on one CityFrame race; each worker thread makes its
// own CityFrame per city (creation is cheap: no database, no grids). A CityFrame may move to
// another thread between uses.
class CityFrame {
 public:
  // The AV2 frame of `code_or_city_name` (see FindAv2CityFrame).
  static absl::StatusOr<std::unique_ptr<CityFrame>> Create(std::string_view code_or_city_name);
  // Any UTM-north frame, for data outside the six AV2 cities.
  static absl::StatusOr<std::unique_ptr<CityFrame>> Create(const CityFrameParams& params);

  CityFrame(const CityFrame&) = delete;
  CityFrame& operator=(const CityFrame&) = delete;
  ~CityFrame();

  const CityFrameParams& Params() const;

  absl::StatusOr<CityPoint> ToCity(LonLat wgs84);
  absl::StatusOr<LonLat> ToWgs84(CityPoint city);

  // Batched conversions through one proj_trans_generic call. `out` must have the size of `in` and
  // must not overlap it. An error names the first point PROJ could not convert; the other points
  // of `out` are then unspecified.
  absl::Status ToCity(absl::Span<const LonLat> wgs84, absl::Span<CityPoint> out);
  absl::Status ToWgs84(absl::Span<const CityPoint> city, absl::Span<LonLat> out);

  // ToCity that also gives the grid factors at each point, for turning headings and velocities
  // from ENU into the city frame. Each point is converted together with a probe 1e-5 degrees
  // (1.1 m) along its meridian, in the same proj_trans_generic call: the probe's direction gives
  // the convergence and its length the scale: within 1e-8 of proj_factors, for about 0.4 us a
  // point against 1.3 us for ToCity plus proj_factors. `factors` must have the size of `wgs84`.
  absl::Status ToCity(absl::Span<const LonLat> wgs84, absl::Span<CityPoint> out,
                      absl::Span<GridFactors> factors);

 private:
  struct Impl;
  explicit CityFrame(std::unique_ptr<Impl> impl);

  std::unique_ptr<Impl> impl_;
};

}  // namespace hivt::geo

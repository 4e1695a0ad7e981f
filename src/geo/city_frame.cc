// CityFrame: PROJ pipelines for the AV2 city frames; RAII over PJ_CONTEXT and PJ.
#include "geo/city_frame.h"

#include <array>
#include <cmath>
#include <utility>
#include <vector>

#include <absl/strings/str_cat.h>
#include <proj.h>

#include "common/shortest_decimal.h"
#include "geo/proj_handles.h"

namespace hivt::geo {
namespace {

// data/geo/av2_city_frames.json, digit for digit (tests/geo compares the two). The easting and
// northing are the origin's UTM coordinates; the frame is defined by them, not by the lat/lon.
// A function-local static: CityFrameParams owns strings, so it is not a literal type, and this way
// there is no initialisation-order question for callers in other static initialisers.
const std::array<CityFrameParams, 6>& Av2Frames() {
  static const std::array<CityFrameParams, 6> frames = {{
      {"ATX", "austin", 30.27464237939507, -97.7404457407424, 14, 621150.0274805943,
       3349889.999564846},
      {"DTW", "dearborn", 42.29993066912924, -83.17555750783717, 17, 320669.93464632105,
       4685369.998813102},
      {"MIA", "miami", 25.77452579915163, -80.19656914449405, 17, 580560.0087868234,
       2850959.9998887307},
      {"PAO", "palo-alto", 37.416065, -122.13571963362166, 10, 576480.0005919499,
       4141379.935333304},
      {"PIT", "pittsburgh", 40.44177902989321, -80.01294377242584, 17, 583710.0070315006,
       4477259.999832617},
      {"WDC", "washington-dc", 38.889377, -77.0355047439081, 18, 323459.99969330523,
       4306469.987038729},
  }};
  return frames;
}

// Debian's abseil keeps its own string_view type, which StrCat needs.
absl::string_view Absl(std::string_view text) {
  return absl::string_view(text.data(), text.size());
}

bool IsFinite(double a, double b) { return std::isfinite(a) && std::isfinite(b); }

constexpr double kRadPerDeg = M_PI / 180.0;
// The probe's step along the meridian: 1.1 m, long enough that rounding in the projected
// coordinates (~1e-11 m) stays below 1e-10 of it, short enough that the meridian's curvature in
// the grid changes its direction by under 1e-8 rad.
constexpr double kProbeDeg = 1e-5;

// The WGS84 ellipsoid's meridional radius of curvature at latitude `lat_rad` (metres).
double MeridionalRadiusM(double lat_rad) {
  constexpr double kA = 6'378'137.0;
  constexpr double kF = 1.0 / 298.257223563;
  constexpr double kE2 = kF * (2.0 - kF);
  const double s = std::sin(lat_rad);
  return kA * (1.0 - kE2) / std::pow(1.0 - kE2 * s * s, 1.5);
}

}  // namespace

bool SameGrid(const CityFrameParams& a, const CityFrameParams& b) {
  return a.utm_zone == b.utm_zone && a.origin_easting_m == b.origin_easting_m &&
         a.origin_northing_m == b.origin_northing_m;
}

absl::Span<const CityFrameParams> Av2CityFrames() { return Av2Frames(); }

absl::StatusOr<CityFrameParams> FindAv2CityFrame(std::string_view code_or_city_name) {
  for (const CityFrameParams& params : Av2Frames()) {
    if (params.code == code_or_city_name || params.city_name == code_or_city_name) return params;
  }
  return absl::NotFoundError(absl::StrCat("city \"", Absl(code_or_city_name),
                                          "\": not an Argoverse 2 city (expected one of ATX, DTW, "
                                          "MIA, PAO, PIT, WDC or its scene city name)"));
}

std::string CityToLonLatPipeline(const CityFrameParams& params) {
  return absl::StrCat(
      "+proj=pipeline +step +proj=affine +xoff=", ShortestDecimal(params.origin_easting_m),
      " +yoff=", ShortestDecimal(params.origin_northing_m),
      " +step +inv +proj=utm +zone=", params.utm_zone,
      " +ellps=WGS84 +step +proj=unitconvert +xy_in=rad +xy_out=deg");
}

// Destruction order matters: the PJ belongs to the context, so it goes first (members are
// destroyed in reverse order of declaration).
struct CityFrame::Impl {
  CityFrameParams params;
  ProjContextPtr context;
  ProjPtr city_to_lonlat;  // forward: city frame -> lon/lat degrees; inverse: lon/lat -> city

  absl::Status Error(const std::string& what) const {
    return ProjError(context.get(), absl::StrCat("city frame ", params.code, ": ", what));
  }

  // Transforms `count` points held at x[i * stride], y[i * stride] in place. PROJ marks a point it
  // cannot convert with HUGE_VAL and carries on, so callers check every output.
  void Transform(PJ_DIRECTION direction, double* x, double* y, size_t stride_bytes, size_t count) {
    proj_errno_reset(city_to_lonlat.get());
    proj_trans_generic(city_to_lonlat.get(), direction, x, stride_bytes, count, y, stride_bytes,
                       count, nullptr, 0, 0, nullptr, 0, 0);
  }
};

CityFrame::CityFrame(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
CityFrame::~CityFrame() = default;

absl::StatusOr<std::unique_ptr<CityFrame>> CityFrame::Create(std::string_view code_or_city_name) {
  absl::StatusOr<CityFrameParams> params = FindAv2CityFrame(code_or_city_name);
  if (!params.ok()) return params.status();
  return Create(*params);
}

absl::StatusOr<std::unique_ptr<CityFrame>> CityFrame::Create(const CityFrameParams& params) {
  if (params.utm_zone < 1 || params.utm_zone > 60) {
    return absl::InvalidArgumentError(
        absl::StrCat("city frame ", params.code, ": utm_zone ", params.utm_zone, " not in 1..60"));
  }
  if (!IsFinite(params.origin_easting_m, params.origin_northing_m)) {
    return absl::InvalidArgumentError(
        absl::StrCat("city frame ", params.code, ": origin easting/northing not finite"));
  }
  auto impl = std::make_unique<Impl>();
  impl->params = params;
  impl->context = CreateQuietProjContext();
  if (impl->context == nullptr) return absl::InternalError("proj_context_create failed");
  const std::string pipeline = CityToLonLatPipeline(params);
  impl->city_to_lonlat.reset(proj_create(impl->context.get(), pipeline.c_str()));
  if (impl->city_to_lonlat == nullptr) {
    return impl->Error(absl::StrCat("proj_create(\"", pipeline, "\") failed"));
  }
  return std::unique_ptr<CityFrame>(new CityFrame(std::move(impl)));
}

const CityFrameParams& CityFrame::Params() const { return impl_->params; }

absl::StatusOr<CityPoint> CityFrame::ToCity(LonLat wgs84) {
  CityPoint out;
  if (absl::Status status = ToCity(absl::MakeConstSpan(&wgs84, 1), absl::MakeSpan(&out, 1));
      !status.ok()) {
    return status;
  }
  return out;
}

absl::StatusOr<LonLat> CityFrame::ToWgs84(CityPoint city) {
  LonLat out;
  if (absl::Status status = ToWgs84(absl::MakeConstSpan(&city, 1), absl::MakeSpan(&out, 1));
      !status.ok()) {
    return status;
  }
  return out;
}

absl::Status CityFrame::ToCity(absl::Span<const LonLat> wgs84, absl::Span<CityPoint> out) {
  if (out.size() != wgs84.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("ToCity: ", wgs84.size(), " inputs but ", out.size(), " outputs"));
  }
  for (size_t i = 0; i < wgs84.size(); ++i) {
    if (!IsFinite(wgs84[i].lon_deg, wgs84[i].lat_deg)) {
      return absl::InvalidArgumentError(absl::StrCat("ToCity: point ", i, ": not finite"));
    }
    out[i] = CityPoint{wgs84[i].lon_deg, wgs84[i].lat_deg};
  }
  if (out.empty()) return absl::OkStatus();
  impl_->Transform(PJ_INV, &out[0].x_m, &out[0].y_m, sizeof(CityPoint), out.size());
  for (size_t i = 0; i < out.size(); ++i) {
    if (!IsFinite(out[i].x_m, out[i].y_m)) {
      return impl_->Error(absl::StrCat("WGS84 -> city: point ", i, " (lon ", wgs84[i].lon_deg,
                                       ", lat ", wgs84[i].lat_deg, ") could not be converted"));
    }
  }
  return absl::OkStatus();
}

absl::Status CityFrame::ToWgs84(absl::Span<const CityPoint> city, absl::Span<LonLat> out) {
  if (out.size() != city.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("ToWgs84: ", city.size(), " inputs but ", out.size(), " outputs"));
  }
  for (size_t i = 0; i < city.size(); ++i) {
    if (!IsFinite(city[i].x_m, city[i].y_m)) {
      return absl::InvalidArgumentError(absl::StrCat("ToWgs84: point ", i, ": not finite"));
    }
    out[i] = LonLat{city[i].x_m, city[i].y_m};
  }
  if (out.empty()) return absl::OkStatus();
  impl_->Transform(PJ_FWD, &out[0].lon_deg, &out[0].lat_deg, sizeof(LonLat), out.size());
  for (size_t i = 0; i < out.size(); ++i) {
    if (!IsFinite(out[i].lon_deg, out[i].lat_deg)) {
      return impl_->Error(absl::StrCat("city -> WGS84: point ", i, " (x ", city[i].x_m, ", y ",
                                       city[i].y_m, ") could not be converted"));
    }
  }
  return absl::OkStatus();
}

absl::Status CityFrame::ToCity(absl::Span<const LonLat> wgs84, absl::Span<CityPoint> out,
                               absl::Span<GridFactors> factors) {
  if (out.size() != wgs84.size() || factors.size() != wgs84.size()) {
    return absl::InvalidArgumentError(absl::StrCat("ToCity: ", wgs84.size(), " inputs but ",
                                                   out.size(), " outputs and ", factors.size(),
                                                   " factors"));
  }
  // Points and probes interleaved: [point 0, probe 0, point 1, probe 1, ...]. A probe steps
  // towards the equator, so none crosses a pole.
  std::vector<CityPoint> both(2 * wgs84.size());
  for (size_t i = 0; i < wgs84.size(); ++i) {
    const LonLat point = wgs84[i];
    if (!IsFinite(point.lon_deg, point.lat_deg)) {
      return absl::InvalidArgumentError(absl::StrCat("ToCity: point ", i, ": not finite"));
    }
    both[2 * i] = CityPoint{point.lon_deg, point.lat_deg};
    both[2 * i + 1] =
        CityPoint{point.lon_deg, point.lat_deg + (point.lat_deg > 0.0 ? -kProbeDeg : kProbeDeg)};
  }
  if (wgs84.empty()) return absl::OkStatus();
  impl_->Transform(PJ_INV, &both[0].x_m, &both[0].y_m, sizeof(CityPoint), both.size());
  for (size_t i = 0; i < wgs84.size(); ++i) {
    const CityPoint point = both[2 * i];
    const CityPoint probe = both[2 * i + 1];
    if (!IsFinite(point.x_m, point.y_m) || !IsFinite(probe.x_m, probe.y_m)) {
      return impl_->Error(absl::StrCat("WGS84 -> city: point ", i, " (lon ", wgs84[i].lon_deg,
                                       ", lat ", wgs84[i].lat_deg, ") could not be converted"));
    }
    out[i] = point;
    // True north in the grid, from the point to a probe north of it (or back from one south).
    const double sign = wgs84[i].lat_deg > 0.0 ? -1.0 : 1.0;
    const double north_x = sign * (probe.x_m - point.x_m);
    const double north_y = sign * (probe.y_m - point.y_m);
    const double mid_lat_rad = (wgs84[i].lat_deg + sign * kProbeDeg / 2.0) * kRadPerDeg;
    const double ground_m = MeridionalRadiusM(mid_lat_rad) * kProbeDeg * kRadPerDeg;
    factors[i] =
        GridFactors{std::atan2(-north_x, north_y), std::hypot(north_x, north_y) / ground_m};
  }
  return absl::OkStatus();
}

}  // namespace hivt::geo

// EnuFrame: PROJ's cart + topocentric pipeline, with the plane-to-ground step solved in closed
// form.
#include "geo/enu_frame.h"

#include <array>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>
#include <proj.h>

#include "geo/proj_handles.h"

namespace hivt::geo {
namespace {

constexpr double kRadPerDeg = M_PI / 180.0;
// WGS84, as PROJ's +ellps=WGS84.
constexpr double kSemiMajorM = 6'378'137.0;
constexpr double kFlattening = 1.0 / 298.257223563;
constexpr double kE2 = kFlattening * (2.0 - kFlattening);

using Vec3 = std::array<double, 3>;

double Dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

// The unit vectors of true east, true north and up (the ellipsoid normal) at a geodetic point,
// in earth-centred coordinates.
struct LocalBasis {
  Vec3 east;
  Vec3 north;
  Vec3 up;
};

LocalBasis BasisAt(LonLat point) {
  const double lon = point.lon_deg * kRadPerDeg;
  const double lat = point.lat_deg * kRadPerDeg;
  const double sin_lon = std::sin(lon), cos_lon = std::cos(lon);
  const double sin_lat = std::sin(lat), cos_lat = std::cos(lat);
  return LocalBasis{{-sin_lon, cos_lon, 0.0},
                    {-sin_lat * cos_lon, -sin_lat * sin_lon, cos_lat},
                    {cos_lat * cos_lon, cos_lat * sin_lon, sin_lat}};
}

// Earth-centred coordinates of a point on the ellipsoid, in units of the semi-major axis.
Vec3 OnEllipsoidInSemiMajorAxes(LonLat point) {
  const double lon = point.lon_deg * kRadPerDeg;
  const double lat = point.lat_deg * kRadPerDeg;
  const double prime_vertical = 1.0 / std::sqrt(1.0 - kE2 * std::sin(lat) * std::sin(lat));
  return {prime_vertical * std::cos(lat) * std::cos(lon),
          prime_vertical * std::cos(lat) * std::sin(lon),
          prime_vertical * (1.0 - kE2) * std::sin(lat)};
}

// The ellipsoid's quadratic form in semi-major-axis units: x^2 + y^2 + z^2 / (1 - e^2) = 1 on it.
double Quadratic(const Vec3& a, const Vec3& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] / (1.0 - kE2);
}

bool IsFinite(double a, double b) { return std::isfinite(a) && std::isfinite(b); }

std::string Pipeline(LonLat origin) {
  return absl::StrCat(
      "+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad +step +proj=cart "
      "+ellps=WGS84 +step +proj=topocentric +ellps=WGS84 +lon_0=",
      absl::StrFormat("%.17g", origin.lon_deg),
      " +lat_0=", absl::StrFormat("%.17g", origin.lat_deg), " +h_0=0");
}

}  // namespace

absl::Status ValidateEnuDistance(EnuPoint point) {
  const double distance_m = std::hypot(point.east_m, point.north_m);
  if (!std::isfinite(distance_m) || distance_m > kMaxEnuDistanceM) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "ENU point (east %.3f, north %.3f m) lies %.3f km from the origin; LOCAL_ENU states must "
        "lie within %.0f km of it (farther out, use LOCAL_UTM)",
        point.east_m, point.north_m, distance_m / 1000.0, kMaxEnuDistanceM / 1000.0));
  }
  return absl::OkStatus();
}

// Destruction order matters: the PJ belongs to the context, so it goes first.
struct EnuFrame::Impl {
  LonLat origin;
  LocalBasis basis{};  // at the origin: the plane's axes and its normal
  Vec3 origin_ecef{};  // in semi-major axes
  ProjContextPtr context;
  ProjPtr lonlat_to_enu;  // forward: lon/lat degrees, height -> e, n, up; inverse: back

  absl::Status Error(const std::string& what) const {
    return ProjError(context.get(), absl::StrCat("ENU frame at lon ", origin.lon_deg, ", lat ",
                                                 origin.lat_deg, ": ", what));
  }

  // How far along the origin's normal the plane point (e, n) lies above the ellipsoid, negated:
  // the `up` at which the line (e, n, up) meets it. With w = e east + n north, the line
  // origin + w + up * normal meets the ellipsoid where a up^2 + b up + c = 0 in the quadratic
  // form Q; Q(origin, w) vanishes (Q(origin, .) is the normal, w is in the plane), so c = Q(w, w)
  // has no cancellation, and the root near 0 is -2c / (b + sqrt(b^2 - 4ac)). NaN where the line
  // misses the ellipsoid.
  double UpOnEllipsoidM(EnuPoint point) const {
    Vec3 w;
    for (int k = 0; k < 3; ++k) {
      w[k] = (point.east_m * basis.east[k] + point.north_m * basis.north[k]) / kSemiMajorM;
    }
    Vec3 start;
    for (int k = 0; k < 3; ++k) start[k] = origin_ecef[k] + w[k];
    const double a = Quadratic(basis.up, basis.up);
    const double b = 2.0 * Quadratic(start, basis.up);
    const double c = Quadratic(w, w);
    const double discriminant = b * b - 4.0 * a * c;
    if (discriminant < 0.0 || b <= 0.0) return NAN;
    return -2.0 * c / (b + std::sqrt(discriminant)) * kSemiMajorM;
  }
};

EnuFrame::EnuFrame(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
EnuFrame::~EnuFrame() = default;

absl::StatusOr<std::unique_ptr<EnuFrame>> EnuFrame::Create(LonLat origin) {
  if (!IsFinite(origin.lon_deg, origin.lat_deg) || std::abs(origin.lat_deg) > 90.0) {
    return absl::InvalidArgumentError(absl::StrCat("ENU frame: origin (lon ", origin.lon_deg,
                                                   ", lat ", origin.lat_deg,
                                                   ") is not a point on the globe"));
  }
  auto impl = std::make_unique<Impl>();
  impl->origin = origin;
  impl->basis = BasisAt(origin);
  impl->origin_ecef = OnEllipsoidInSemiMajorAxes(origin);
  impl->context = CreateQuietProjContext();
  if (impl->context == nullptr) return absl::InternalError("proj_context_create failed");
  const std::string pipeline = Pipeline(origin);
  impl->lonlat_to_enu.reset(proj_create(impl->context.get(), pipeline.c_str()));
  if (impl->lonlat_to_enu == nullptr) {
    return impl->Error(absl::StrCat("proj_create(\"", pipeline, "\") failed"));
  }
  return std::unique_ptr<EnuFrame>(new EnuFrame(std::move(impl)));
}

LonLat EnuFrame::Origin() const { return impl_->origin; }

absl::Status EnuFrame::ToEnu(absl::Span<const LonLat> wgs84, absl::Span<EnuPoint> out) {
  if (out.size() != wgs84.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("ToEnu: ", wgs84.size(), " inputs but ", out.size(), " outputs"));
  }
  for (size_t i = 0; i < wgs84.size(); ++i) {
    if (!IsFinite(wgs84[i].lon_deg, wgs84[i].lat_deg)) {
      return absl::InvalidArgumentError(absl::StrCat("ToEnu: point ", i, ": not finite"));
    }
    out[i] = EnuPoint{wgs84[i].lon_deg, wgs84[i].lat_deg};
  }
  if (out.empty()) return absl::OkStatus();
  std::vector<double> height_then_up(out.size(), 0.0);  // on the ellipsoid going in
  proj_errno_reset(impl_->lonlat_to_enu.get());
  proj_trans_generic(impl_->lonlat_to_enu.get(), PJ_FWD, &out[0].east_m, sizeof(EnuPoint),
                     out.size(), &out[0].north_m, sizeof(EnuPoint), out.size(),
                     height_then_up.data(), sizeof(double), out.size(), nullptr, 0, 0);
  for (size_t i = 0; i < out.size(); ++i) {
    if (!IsFinite(out[i].east_m, out[i].north_m)) {
      return impl_->Error(absl::StrCat("WGS84 -> ENU: point ", i, " (lon ", wgs84[i].lon_deg,
                                       ", lat ", wgs84[i].lat_deg, ") could not be converted"));
    }
  }
  return absl::OkStatus();
}

absl::Status EnuFrame::ToWgs84(absl::Span<const EnuPoint> enu, absl::Span<LonLat> out) {
  if (out.size() != enu.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("ToWgs84: ", enu.size(), " inputs but ", out.size(), " outputs"));
  }
  std::vector<double> up_then_height(enu.size());
  for (size_t i = 0; i < enu.size(); ++i) {
    if (!IsFinite(enu[i].east_m, enu[i].north_m)) {
      return absl::InvalidArgumentError(absl::StrCat("ToWgs84: point ", i, ": not finite"));
    }
    up_then_height[i] = impl_->UpOnEllipsoidM(enu[i]);
    if (std::isnan(up_then_height[i])) {
      return absl::InvalidArgumentError(absl::StrCat("ENU -> WGS84: point ", i, " (east ",
                                                     enu[i].east_m, ", north ", enu[i].north_m,
                                                     " m): its normal line misses the ellipsoid"));
    }
    out[i] = LonLat{enu[i].east_m, enu[i].north_m};
  }
  if (out.empty()) return absl::OkStatus();
  proj_errno_reset(impl_->lonlat_to_enu.get());
  proj_trans_generic(impl_->lonlat_to_enu.get(), PJ_INV, &out[0].lon_deg, sizeof(LonLat),
                     out.size(), &out[0].lat_deg, sizeof(LonLat), out.size(), up_then_height.data(),
                     sizeof(double), out.size(), nullptr, 0, 0);
  for (size_t i = 0; i < out.size(); ++i) {
    if (!IsFinite(out[i].lon_deg, out[i].lat_deg)) {
      return impl_->Error(absl::StrCat("ENU -> WGS84: point ", i, " (east ", enu[i].east_m,
                                       ", north ", enu[i].north_m, " m) could not be converted"));
    }
  }
  return absl::OkStatus();
}

EnuPlaneAxes EnuFrame::AxesAt(LonLat point) const {
  const LocalBasis at = BasisAt(point);
  const LocalBasis& plane = impl_->basis;
  EnuPlaneAxes axes;
  // The plane point of a ground point is its offset's projection on the plane's axes (ToEnu drops
  // the normal component), so a step's image is its projection too.
  axes.true_east = EnuPoint{Dot(at.east, plane.east), Dot(at.east, plane.north)};
  axes.true_north = EnuPoint{Dot(at.north, plane.east), Dot(at.north, plane.north)};
  axes.true_east_angle_rad = std::atan2(axes.true_east.north_m, axes.true_east.east_m);
  return axes;
}

}  // namespace hivt::geo

// EnuFrame: a local tangent plane (LOCAL_ENU: x east, y north at a WGS84 origin, metres) and
// WGS84 <-> plane conversion through PROJ's topocentric conversion (docs/api.md section 2).
#pragma once

#include <memory>

#include <absl/status/status.h>
#include <absl/status/statusor.h>
#include <absl/types/span.h>

#include "geo/city_frame.h"

namespace hivt::geo {

struct EnuPoint {
  double east_m = 0.0;   // on the tangent plane, along true east at the origin
  double north_m = 0.0;  // on the tangent plane, along true north at the origin
};

// How far from the origin ENU states may lie: at 10 km the plane already stands 7.8 m above the
// ground, and farther out LOCAL_UTM is the frame to use.
inline constexpr double kMaxEnuDistanceM = 10'000.0;

// InvalidArgument, with both coordinates and the distance, for a point that is not finite or lies
// farther than kMaxEnuDistanceM from the origin. The conversions themselves take any distance
// (their sub-millimetre round trip is what is tested up to 10 km); the service calls this first
// so that the error names the state.
absl::Status ValidateEnuDistance(EnuPoint point);

// How true east and true north at a point on the ellipsoid lie on the plane.
struct EnuPlaneAxes {
  // The counter-clockwise angle from the plane's +x to true east at the point: 0 on the origin's
  // meridian, about (lon - origin lon) * sin(origin lat), 1.6e-3 rad 10 km east of an origin at
  // 45 degrees (it grows as tan(origin lat)). A heading (counter-clockwise from true east at the
  // point) gains it on the plane only to within the plane's shear, (d/R)^2 / 2 = 1.2e-6 rad at
  // 10 km; the images below turn headings and velocities exactly.
  double true_east_angle_rad = 0.0;
  // Plane images of 1 m steps on the ellipsoid towards true east and true north at the point:
  // exact for the projection ToWgs84 inverts (their lengths fall to cos(d/R), 0.9999988 at 10 km).
  EnuPoint true_east;
  EnuPoint true_north;
};

// Converts between WGS84 on the ellipsoid (height 0) and one tangent plane. Owns one PROJ context
// and one transformation (cartesian, then topocentric at the origin).
//
// The plane and the ellipsoid meet only at the origin, so the frame chooses how a plane point
// (e, n) reaches the ground: along the origin's normal, the line (e, n, up) of the topocentric
// frame, to where it meets the ellipsoid (up = about -d^2/2R, found in closed form, then one
// batched inverse PROJ call). ToEnu drops `up`, so the two are exact inverses: the round trip in
// either direction stays below 1e-6 m wherever the line meets the ellipsoid near the origin.
//
// Thread safety: as CityFrame, confined to one thread at a time (PROJ keeps per-call state); it
// may move to another thread between uses.
class EnuFrame {
 public:
  // InvalidArgument for an origin that is not finite or not on the globe.
  static absl::StatusOr<std::unique_ptr<EnuFrame>> Create(LonLat origin);

  EnuFrame(const EnuFrame&) = delete;
  EnuFrame& operator=(const EnuFrame&) = delete;
  ~EnuFrame();

  LonLat Origin() const;

  // Batched conversions through one proj_trans_generic call each. `out` must have the size of the
  // input and must not overlap it. An error names the first point that could not be converted;
  // the other points of `out` are then unspecified.
  absl::Status ToEnu(absl::Span<const LonLat> wgs84, absl::Span<EnuPoint> out);
  absl::Status ToWgs84(absl::Span<const EnuPoint> enu, absl::Span<LonLat> out);

  // The axes at `point` (closed form, no PROJ call).
  EnuPlaneAxes AxesAt(LonLat point) const;

 private:
  struct Impl;
  explicit EnuFrame(std::unique_ptr<Impl> impl);

  std::unique_ptr<Impl> impl_;
};

}  // namespace hivt::geo

// SceneFrame: the city <-> scene frame transform of docs/spec/preprocessing.md 0 and 3.3, in
// float64, and the angle wrap both preprocessing and decoding use.
#pragma once

#include <cmath>

namespace hivt::scene {

struct Vec2 {
  double x = 0.0;
  double y = 0.0;
};

// wrap(a) = a - 2 pi floor((a + pi) / 2 pi), into [-pi, pi) (docs/spec/preprocessing.md 0).
inline double WrapAngle(double angle_rad) {
  constexpr double kTwoPi = 2.0 * M_PI;
  return angle_rad - kTwoPi * std::floor((angle_rad + M_PI) / kTwoPi);
}

// The frame at `origin` rotated by `theta`: a city point p maps to R(theta)^T (p - origin).
class SceneFrame {
 public:
  SceneFrame(double origin_x_m, double origin_y_m, double theta_rad)
      : origin_x_m_(origin_x_m),
        origin_y_m_(origin_y_m),
        theta_rad_(theta_rad),
        cos_(std::cos(theta_rad)),
        sin_(std::sin(theta_rad)) {}

  double origin_x_m() const { return origin_x_m_; }
  double origin_y_m() const { return origin_y_m_; }
  double theta_rad() const { return theta_rad_; }

  Vec2 ToScene(double x_city_m, double y_city_m) const {
    return VectorToScene(x_city_m - origin_x_m_, y_city_m - origin_y_m_);
  }
  Vec2 VectorToScene(double dx_city_m, double dy_city_m) const {
    return Vec2{cos_ * dx_city_m + sin_ * dy_city_m, -sin_ * dx_city_m + cos_ * dy_city_m};
  }

 private:
  double origin_x_m_;
  double origin_y_m_;
  double theta_rad_;
  double cos_;
  double sin_;
};

}  // namespace hivt::scene

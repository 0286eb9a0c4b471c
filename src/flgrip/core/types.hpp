#pragma once
// Shared fixed-size types. SI units everywhere inside flgrip: rad, rad/s, N*m, kg, m, s.
#include <Eigen/Core>
#include <cmath>
#include <limits>

namespace flgrip {

using Vec2 = Eigen::Vector2d;
using Mat2 = Eigen::Matrix2d;

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kInf = std::numeric_limits<double>::infinity();

inline constexpr double deg_to_rad(double deg) { return deg * (kPi / 180.0); }
inline constexpr double rad_to_deg(double rad) { return rad * (180.0 / kPi); }

inline bool all_finite(const Vec2& v) { return std::isfinite(v[0]) && std::isfinite(v[1]); }

}  // namespace flgrip

#pragma once
// Forward-mode dual numbers for the smooth evaluator's CVODES sensitivities (sim/sensitivity.cpp):
// a value and its derivatives along kDualDirections directions. A Scalar of the templated robot
// (model/dynamics.hpp): constants convert implicitly, so `2.0 * x` is Dual(2.0) * x; the
// comparisons compare values and return bool, so the generic select/min/max/clamp of
// core/scalar.hpp apply.
#include <Eigen/Core>
#include <array>
#include <cmath>
#include <limits>

namespace flgrip::sim {

inline constexpr int kDualDirections = 5;

struct Dual {
  double v = 0.0;
  std::array<double, kDualDirections> d{};
  Dual() = default;
  Dual(double value) : v(value) {}  // NOLINT: constants mix freely with duals
};

inline Dual operator+(const Dual& a, const Dual& b) {
  Dual r(a.v + b.v);
  for (int k = 0; k < kDualDirections; ++k) r.d[k] = a.d[k] + b.d[k];
  return r;
}
inline Dual operator-(const Dual& a, const Dual& b) {
  Dual r(a.v - b.v);
  for (int k = 0; k < kDualDirections; ++k) r.d[k] = a.d[k] - b.d[k];
  return r;
}
inline Dual operator-(const Dual& a) {
  Dual r(-a.v);
  for (int k = 0; k < kDualDirections; ++k) r.d[k] = -a.d[k];
  return r;
}
inline Dual operator*(const Dual& a, const Dual& b) {
  Dual r(a.v * b.v);
  for (int k = 0; k < kDualDirections; ++k) r.d[k] = a.d[k] * b.v + a.v * b.d[k];
  return r;
}
inline Dual operator/(const Dual& a, const Dual& b) {
  const double inv = 1.0 / b.v;
  Dual r(a.v * inv);
  for (int k = 0; k < kDualDirections; ++k) r.d[k] = (a.d[k] - r.v * b.d[k]) * inv;
  return r;
}
inline Dual& operator+=(Dual& a, const Dual& b) { return a = a + b; }
inline Dual& operator-=(Dual& a, const Dual& b) { return a = a - b; }
inline Dual& operator*=(Dual& a, const Dual& b) { return a = a * b; }
inline Dual& operator/=(Dual& a, const Dual& b) { return a = a / b; }

// Comparisons on the value (select() in core/scalar.hpp then picks a whole Dual).
inline bool operator<(const Dual& a, const Dual& b) { return a.v < b.v; }
inline bool operator>(const Dual& a, const Dual& b) { return a.v > b.v; }
inline bool operator<=(const Dual& a, const Dual& b) { return a.v <= b.v; }
inline bool operator>=(const Dual& a, const Dual& b) { return a.v >= b.v; }
inline bool operator==(const Dual& a, const Dual& b) { return a.v == b.v; }
inline bool operator!=(const Dual& a, const Dual& b) { return a.v != b.v; }

// Scales the derivative part by f'(v): the chain rule for a scalar function.
inline Dual chain(double value, double slope, const Dual& a) {
  Dual r(value);
  for (int k = 0; k < kDualDirections; ++k) r.d[k] = slope * a.d[k];
  return r;
}
inline Dual sin(const Dual& a) { return chain(std::sin(a.v), std::cos(a.v), a); }
inline Dual cos(const Dual& a) { return chain(std::cos(a.v), -std::sin(a.v), a); }
inline Dual tanh(const Dual& a) {
  const double t = std::tanh(a.v);
  return chain(t, 1.0 - t * t, a);
}

}  // namespace flgrip::sim

namespace Eigen {
/// Lets Eigen's fixed-size matrices (Vec2T<Dual>, Mat2T<Dual>) hold duals.
template <>
struct NumTraits<flgrip::sim::Dual> : GenericNumTraits<double> {
  using Real = flgrip::sim::Dual;
  using NonInteger = flgrip::sim::Dual;
  using Nested = flgrip::sim::Dual;
  using Literal = flgrip::sim::Dual;
  enum {
    IsComplex = 0,
    IsInteger = 0,
    IsSigned = 1,
    RequireInitialization = 1,
    ReadCost = 1 + flgrip::sim::kDualDirections,
    AddCost = 1 + flgrip::sim::kDualDirections,
    MulCost = 1 + 3 * flgrip::sim::kDualDirections
  };
  static inline Real epsilon() { return Real(std::numeric_limits<double>::epsilon()); }
  static inline Real dummy_precision() { return Real(1e-12); }
  static inline Real highest() { return Real(std::numeric_limits<double>::max()); }
  static inline Real lowest() { return Real(std::numeric_limits<double>::lowest()); }
  static inline int digits10() { return std::numeric_limits<double>::digits10; }
};
}  // namespace Eigen

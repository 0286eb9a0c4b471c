#pragma once
// The number type of the templated robot (model::ModelTpl, the trapezoid's sample, the control
// law): double for simulation, the sensitivities' dual number (sim/dual.hpp), ceres::Jet for
// identification (ident/jet.hpp), and later a SIMD batch of doubles.
//
// Templated code never branches on a value: a decision that depends on a state or parameter
// value is written with select(), min(), max() or clamp() below. These are the customization
// point: the double versions here compute exactly what the ternary operator and std::clamp
// compute; a scalar whose comparisons return a plain bool (Dual, Jet) uses the generic
// templates; a SIMD batch, whose comparisons return a lane mask, provides its own select()
// (e.g. xsimd::select), found by argument-dependent lookup. Structural, batch-uniform flags
// (the law kind, friction or integral action present) and time and phase, which stay double,
// are ordinary branches.
#include <Eigen/Core>

namespace flgrip {

template <class S>
using Vec2T = Eigen::Matrix<S, 2, 1>;
template <class S>
using Mat2T = Eigen::Matrix<S, 2, 2>;

/// condition ? a : b, both arms evaluated (no short circuit).
template <class S>
inline S select(bool condition, const S& a, const S& b) {
  return condition ? a : b;
}

/// Logical and of two comparison results (`&&` on bool; a SIMD mask overloads it as `&`).
inline bool both(bool a, bool b) { return a && b; }

/// The smaller of a and b (a when they compare equal, as std::min).
template <class S>
inline S min(const S& a, const S& b) {
  return select(b < a, b, a);
}

/// The larger of a and b (a when they compare equal, as std::max).
template <class S>
inline S max(const S& a, const S& b) {
  return select(a < b, b, a);
}

/// v limited to [lo, hi]: the same comparisons in the same order as std::clamp (a NaN v stays).
template <class S>
inline S clamp(const S& v, const S& lo, const S& hi) {
  return select(v < lo, lo, select(hi < v, hi, v));
}

}  // namespace flgrip

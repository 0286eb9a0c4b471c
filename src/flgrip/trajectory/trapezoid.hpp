#pragma once
// Trapezoidal velocity profiles (paper section 3, eq. 13-19): a queryable value in the spirit of
// Ruckig's Trajectory::at_time. Conventions: t = 0 is the start of the move; before it the profile
// holds q_start, after Tf it holds q_goal. Phase intervals are half-open [start, end), so ddq is
// right-continuous at the breakpoints Ta, Tf - Ta and Tf (the paper writes them left-open; only the
// value exactly at a breakpoint differs).
#include <array>
#include <string_view>

#include "flgrip/core/enum_names.hpp"
#include "flgrip/core/scalar.hpp"
#include "flgrip/core/types.hpp"

namespace flgrip::trajectory {

enum class Phase { accelerate = 0, cruise = 1, decelerate = 2, hold = 3 };
inline constexpr EnumNames<Phase, 4> kPhaseNames{{{Phase::accelerate, "accelerate"}, {Phase::cruise, "cruise"}, {Phase::decelerate, "decelerate"}, {Phase::hold, "hold"}}};
inline constexpr int kNumPhases = 4;
std::string_view to_string(Phase phase);

/// Position, velocity and acceleration of one joint [rad, rad/s, rad/s^2], on any scalar S
/// (core/scalar.hpp).
template <class S>
struct JointSampleTpl {
  S q, dq, ddq;
};
using JointSample = JointSampleTpl<double>;

/// Paper eq. 18, qdd_max = (q_goal - q_start) / (Ta (Tf - Ta)), with Ta on any scalar.
template <class S>
S trapezoid_peak_acceleration(double q_start, double q_goal, double Tf, const S& Ta) {
  return (q_goal - q_start) / (Ta * (Tf - Ta));
}

/// How the position of the accelerate and decelerate phases is multiplied out. `product`,
/// q_start + ((0.5 a) t) t, is the simulator's; `time_factor`, q_start + (0.5 t^2) a (one scalar
/// multiply; no special case at t <= 0, which the smooth evaluator never reaches), is the smooth
/// evaluator's. The two round differently in the last bit and CVODES' step control amplifies that,
/// so each keeps its own order to keep its results bit-identical (docs/model.md).
enum class PositionForm { product, time_factor };

/// Paper eq. 14-16 with the given phase's formula, t clamped to the move for the hold phases:
/// the one evaluation of the trapezoid, on any scalar for Ta and the peak acceleration a (the
/// sensitivities differentiate it wrt Ta). Time and phase are double: a batch of scalars shares
/// them, so the branches here are on time and phase only.
template <PositionForm kForm = PositionForm::product, class S>
JointSampleTpl<S> trapezoid_sample(double q_start, double q_goal, double Tf, const S& Ta, const S& a,
                                   double t, Phase phase) {
  constexpr bool kTimeFactor = kForm == PositionForm::time_factor;
  switch (phase) {
    case Phase::accelerate:
      if constexpr (kTimeFactor) {
        return {q_start + S(0.5 * t * t) * a, a * t, a};
      } else {
        if (t <= 0.0) return {S(q_start), S(0.0), t < 0.0 ? S(0.0) : a};
        return {q_start + 0.5 * a * t * t, a * t, a};
      }
    case Phase::cruise:
      return {q_start + a * Ta * (t - 0.5 * Ta), a * Ta, S(0.0)};
    case Phase::decelerate: {
      const double r = Tf - t;
      if constexpr (kTimeFactor) return {q_goal - S(0.5 * r * r) * a, a * r, -a};
      else return {q_goal - 0.5 * a * r * r, a * r, -a};
    }
    case Phase::hold:
      return {S(q_goal), S(0.0), S(0.0)};
  }
  return {S(q_goal), S(0.0), S(0.0)};
}

/// One joint's trapezoidal profile from (q_start, q_goal, Tf, Ta).
class TrapezoidProfile {
 public:
  /// Paper eq. 18: qdd_max = (q_goal - q_start) / (Ta (Tf - Ta)). Throws InputError naming
  /// `where` unless all values are finite, Tf > 0 and 0 < Ta <= Tf / 2.
  static TrapezoidProfile from_times(double q_start, double q_goal, double Tf, double Ta,
                                     std::string_view where = "trajectory");

  /// Samples at time t, choosing the phase from t.
  JointSample at(double t) const { return at(t, phase_at(t)); }
  /// Samples with the given phase's formula (used by the simulator inside a segment so that the
  /// value at a breakpoint belongs to the segment being integrated).
  JointSample at(double t, Phase phase) const;
  /// Samples with the given phase's formula for another Ta on any scalar (q_start, q_goal and Tf
  /// as stored); at(t, phase, Ta()) == at(t, phase) in the default form.
  template <PositionForm kForm = PositionForm::product, class S>
  JointSampleTpl<S> at(double t, Phase phase, const S& Ta) const {
    return trapezoid_sample<kForm>(q_start_, q_goal_, Tf_, Ta,
                                   trapezoid_peak_acceleration(q_start_, q_goal_, Tf_, Ta), t, phase);
  }
  Phase phase_at(double t) const;

  double q_start() const { return q_start_; }
  double q_goal() const { return q_goal_; }
  double Tf() const { return Tf_; }
  double Ta() const { return Ta_; }
  double qdd_max() const { return qdd_max_; }             ///< signed peak acceleration [rad/s^2]
  double qd_max() const { return qdd_max_ * Ta_; }        ///< signed cruise velocity (eq. 13)
  bool is_triangular() const { return 2.0 * Ta_ == Tf_; }

 private:
  double q_start_ = 0, q_goal_ = 0, Tf_ = 1, Ta_ = 0.5, qdd_max_ = 0;
};

/// Position, velocity and acceleration of both joints.
template <class S>
struct ReferenceTpl {
  Vec2T<S> q, dq, ddq;
};
using Reference = ReferenceTpl<double>;

/// Both joints moving together with a common Tf and Ta, as in the paper.
class TrapezoidTrajectory {
 public:
  /// The paper's form: given Tf and Ta (0 < Ta <= Tf/2).
  static TrapezoidTrajectory from_times(const Vec2& q_start, const Vec2& q_goal, double Tf,
                                        double Ta, std::string_view where = "trajectory");
  /// The limits form: the shortest synchronized move with |dq_i| <= v_max_i, |ddq_i| <= a_max_i
  /// and a common Ta (trapezoidal, or triangular when no joint can reach its v_max). Throws
  /// InputError unless limits are finite and > 0. Moves shorter than min_duration [s] are
  /// stretched to it (still within the limits); a zero displacement gives a rest profile.
  static TrapezoidTrajectory from_limits(const Vec2& q_start, const Vec2& q_goal,
                                         const Vec2& v_max, const Vec2& a_max,
                                         double min_duration = 1e-3,
                                         std::string_view where = "trajectory");

  Reference at(double t) const { return at(t, phase_at(t)); }
  Reference at(double t, Phase phase) const;
  /// Both joints with the given phase's formula for another Ta on any scalar.
  template <PositionForm kForm = PositionForm::product, class S>
  ReferenceTpl<S> at(double t, Phase phase, const S& Ta) const {
    const JointSampleTpl<S> a = joints_[0].at<kForm>(t, phase, Ta), b = joints_[1].at<kForm>(t, phase, Ta);
    return {Vec2T<S>(a.q, b.q), Vec2T<S>(a.dq, b.dq), Vec2T<S>(a.ddq, b.ddq)};
  }
  Phase phase_at(double t) const { return joints_[0].phase_at(t); }

  const TrapezoidProfile& joint(int i) const { return joints_[i]; }
  double Tf() const { return joints_[0].Tf(); }
  double Ta() const { return joints_[0].Ta(); }
  /// Start time of each phase: {0, Ta, Tf - Ta, Tf}; for a triangle Ta == Tf - Ta.
  std::array<double, kNumPhases> phase_starts() const;

 private:
  std::array<TrapezoidProfile, 2> joints_;
};

}  // namespace flgrip::trajectory

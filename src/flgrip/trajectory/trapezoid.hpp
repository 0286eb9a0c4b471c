#pragma once
// Trapezoidal velocity profiles (paper section 3, eq. 13-19): a queryable value in the spirit of
// Ruckig's Trajectory::at_time. Conventions: t = 0 is the start of the move; before it the profile
// holds q_start, after Tf it holds q_goal. Phase intervals are half-open [start, end), so ddq is
// right-continuous at the breakpoints Ta, Tf - Ta and Tf (the paper writes them left-open; only the
// value exactly at a breakpoint differs).
#include <array>
#include <string_view>

#include "flgrip/core/enum_names.hpp"
#include "flgrip/core/types.hpp"

namespace flgrip::trajectory {

enum class Phase { accelerate = 0, cruise = 1, decelerate = 2, hold = 3 };
inline constexpr EnumNames<Phase, 4> kPhaseNames{{{Phase::accelerate, "accelerate"}, {Phase::cruise, "cruise"}, {Phase::decelerate, "decelerate"}, {Phase::hold, "hold"}}};
inline constexpr int kNumPhases = 4;
std::string_view to_string(Phase phase);

/// Position, velocity and acceleration of one joint [rad, rad/s, rad/s^2].
struct JointSample {
  double q, dq, ddq;
};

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
struct Reference {
  Vec2 q, dq, ddq;
};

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

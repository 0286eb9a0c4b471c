#include "flgrip/trajectory/trapezoid.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "flgrip/core/error.hpp"

namespace flgrip::trajectory {

std::string_view to_string(Phase phase) { return enum_name(kPhaseNames, phase); }

TrapezoidProfile TrapezoidProfile::from_times(double q_start, double q_goal, double Tf, double Ta,
                                              std::string_view where) {
  require(std::isfinite(q_start), where, "q_start", q_start, "must be finite");
  require(std::isfinite(q_goal), where, "q_goal", q_goal, "must be finite");
  require(std::isfinite(Tf) && Tf > 0.0, where, "tf", Tf, "must be a finite number > 0 s");
  require(std::isfinite(Ta) && Ta > 0.0, where, "ta", Ta, "must be a finite number > 0 s");
  require(Ta <= 0.5 * Tf, where, "ta", Ta,
          "must be <= tf / 2 = " + format_number(0.5 * Tf) + " s (paper eq. 19)");
  TrapezoidProfile p;
  p.q_start_ = q_start;
  p.q_goal_ = q_goal;
  p.Tf_ = Tf;
  p.Ta_ = Ta;
  p.qdd_max_ = trapezoid_peak_acceleration(q_start, q_goal, Tf, Ta);  // eq. 18
  return p;
}

Phase TrapezoidProfile::phase_at(double t) const {
  if (t < Ta_) return Phase::accelerate;
  if (t < Tf_ - Ta_) return Phase::cruise;
  if (t < Tf_) return Phase::decelerate;
  return Phase::hold;
}

JointSample TrapezoidProfile::at(double t, Phase phase) const {
  return trapezoid_sample(q_start_, q_goal_, Tf_, Ta_, qdd_max_, t, phase);
}

TrapezoidTrajectory TrapezoidTrajectory::from_times(const Vec2& q_start, const Vec2& q_goal,
                                                    double Tf, double Ta, std::string_view where) {
  TrapezoidTrajectory tr;
  for (int i = 0; i < 2; ++i) {
    const std::string joint_where = std::string(where) + " (joint " + std::to_string(i + 1) + ")";
    tr.joints_[i] = TrapezoidProfile::from_times(q_start[i], q_goal[i], Tf, Ta, joint_where);
  }
  return tr;
}

// Synchronized time-optimal move with a common Ta (docs/trajectory.md): with D_i = |dq_i|,
// V = max D_i / v_i and A = max D_i / a_i, the cruise-end time u = Tf - Ta must satisfy u >= V,
// Ta u >= A and Ta <= u; Tf = Ta + u is smallest for u = max(V, sqrt(A)), Ta = A / u.
TrapezoidTrajectory TrapezoidTrajectory::from_limits(const Vec2& q_start, const Vec2& q_goal,
                                                     const Vec2& v_max, const Vec2& a_max,
                                                     double min_duration, std::string_view where) {
  double V = 0.0, A = 0.0;
  for (int i = 0; i < 2; ++i) {
    const std::string n = std::to_string(i + 1);
    require(std::isfinite(v_max[i]) && v_max[i] > 0.0, where, "v_max" + n, v_max[i],
            "must be a finite number > 0");
    require(std::isfinite(a_max[i]) && a_max[i] > 0.0, where, "a_max" + n, a_max[i],
            "must be a finite number > 0");
    require(std::isfinite(q_start[i]), where, "q" + n + "_start", q_start[i], "must be finite");
    require(std::isfinite(q_goal[i]), where, "q" + n + "_goal", q_goal[i], "must be finite");
    const double D = std::abs(q_goal[i] - q_start[i]);
    V = std::max(V, D / v_max[i]);
    A = std::max(A, D / a_max[i]);
  }
  double u = std::max(V, std::sqrt(A));
  // Triangle when no joint reaches its v_max: Ta = u exactly (A / u may round one ulp off).
  double Ta = V <= std::sqrt(A) ? u : A / u;
  if (Ta + u < min_duration) {
    // A (near-)zero move: stretch the cruise to the minimum duration, which keeps u >= V,
    // Ta u >= A and Ta <= u; with no motion at all, use a triangle of that duration.
    if (Ta > 0.0) {
      u = min_duration - Ta;
    } else {
      u = 0.5 * min_duration;
      Ta = 0.5 * min_duration;
    }
  }
  Ta = std::min(Ta, u);  // guard rounding so that Ta <= Tf / 2 holds exactly
  return from_times(q_start, q_goal, Ta + u, Ta, where);
}

Reference TrapezoidTrajectory::at(double t, Phase phase) const {
  const JointSample a = joints_[0].at(t, phase), b = joints_[1].at(t, phase);
  return {Vec2(a.q, b.q), Vec2(a.dq, b.dq), Vec2(a.ddq, b.ddq)};
}

std::array<double, kNumPhases> TrapezoidTrajectory::phase_starts() const {
  return {0.0, Ta(), Tf() - Ta(), Tf()};
}

}  // namespace flgrip::trajectory

#pragma once
// What a simulation returns: metrics, solver statistics and a status with a reason. Failures are
// results, never exceptions (error tier 3).
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "flgrip/core/enum_names.hpp"
#include "flgrip/core/types.hpp"
#include "flgrip/trajectory/trapezoid.hpp"

namespace flgrip::sim {

/// non_physical is never set by the simulator: a robustness campaign marks a sample whose drawn
/// parameters are outside their physical range (and so was not simulated) with it.
enum class Status { success, integrator_failure, diverged, max_steps, non_physical };
inline constexpr EnumNames<Status, 5> kStatusNames{{{Status::success, "success"},
                                                    {Status::integrator_failure, "integrator_failure"},
                                                    {Status::diverged, "diverged"},
                                                    {Status::max_steps, "max_steps"},
                                                    {Status::non_physical, "non_physical"}}};
std::string_view to_string(Status status);

/// Tracking metrics per joint, e = q_d - q [rad], tau [N m]. Maxima are refined between
/// integrator steps (Hermite interpolation for e, a parabola for tau), not read only at steps.
struct Metrics {
  Vec2 max_abs_error = Vec2::Zero();
  Vec2 rms_error = Vec2::Zero();           ///< sqrt(1/t_end * integral of e^2 over [0, t_end])
  Vec2 ise = Vec2::Zero();                 ///< integral of e^2 over [0, t_end] [rad^2 s]
  Vec2 error_at_tf = Vec2::Constant(std::nan(""));  ///< |e(Tf)|; NaN if Tf > t_end
  Vec2 final_error = Vec2::Zero();         ///< |e(t_end)|
  /// per Phase; 0 if empty. (Filled explicitly: `{}` leaves Eigen vectors uninitialized.)
  std::array<Vec2, trajectory::kNumPhases> max_abs_error_phase = [] {
    std::array<Vec2, trajectory::kNumPhases> zero;
    zero.fill(Vec2::Zero());
    return zero;
  }();
  Vec2 peak_abs_torque = Vec2::Zero();
  Vec2 peak_abs_velocity = Vec2::Zero();   ///< max |dq_j| at the integrator's step ends [rad/s]
  Vec2 saturated_fraction = Vec2::Zero();  ///< fraction of [0, t_end] with |tau| at its limit
};

struct SolverStats {
  std::int64_t steps = 0;
  std::int64_t rhs_evaluations = 0;
  std::int64_t segments = 0;               ///< integration restarts at breakpoints
  double wall_time = 0.0;                  ///< [s]
};

/// The summary of one simulation.
struct SimSummary {
  Status status = Status::success;
  std::string message;                     ///< reason when status != success
  double t_reached = 0.0;                  ///< time integrated to [s]
  Metrics metrics;
  SolverStats solver;
  bool ok() const { return status == Status::success; }
};

/// One logged row, SI units.
struct LogRow {
  double t;
  Vec2 q, dq, ddq, qd, dqd, ddqd, tau, e;
};

/// What a digital controller logs at its sample k (time t_k = k Ts), SI units.
struct SampleRow {
  double t;       ///< t_k [s]
  Vec2 reading;   ///< the encoder reading the controller used [rad]
  Vec2 command;   ///< the torque computed at t_k (saturated; before any delay) [N m]
  Vec2 applied;   ///< the torque acting over [t_k, t_(k+1)) (delayed command + actuator error) [N m]
};

/// Rows on the uniform output grid 0, dt, 2 dt, ... and t_end; for a digital controller also one
/// SampleRow per sample instant in [0, t_end).
struct TrajectoryLog {
  std::vector<LogRow> rows;
  std::vector<SampleRow> samples;
};

}  // namespace flgrip::sim

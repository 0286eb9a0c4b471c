#include "flgrip/trajectory/trajectory.hpp"

#include "flgrip/core/error.hpp"

namespace flgrip::trajectory {

const TrapezoidTrajectory& Trajectory::trapezoid() const {
  const auto* tr = std::get_if<TrapezoidTrajectory>(&kind_);
  FLGRIP_DEMAND(tr != nullptr);
  return *tr;
}

const FourierTrajectory& Trajectory::fourier() const {
  const auto* f = std::get_if<FourierTrajectory>(&kind_);
  FLGRIP_DEMAND(f != nullptr);
  return *f;
}

Trajectory::Breakpoints Trajectory::breakpoints() const {
  Breakpoints b;
  if (!is_trapezoid()) return b;
  const auto starts = trapezoid().phase_starts();
  for (int k = 1; k < kNumPhases; ++k)
    if (starts[k] > 0.0 && (b.count == 0 || starts[k] > b.times[b.count - 1])) b.times[b.count++] = starts[k];
  return b;
}

Trajectory TrajectoryOptions::make(std::string_view where) const {
  switch (mode) {
    case Mode::times: return TrapezoidTrajectory::from_times(q_start, q_goal, tf, ta, where);
    case Mode::limits: return TrapezoidTrajectory::from_limits(q_start, q_goal, v_max, a_max, 1e-3, where);
    case Mode::fourier: break;
  }
  return FourierTrajectory::make(q_start, base_frequency, harmonics, a, b, where);
}

}  // namespace flgrip::trajectory

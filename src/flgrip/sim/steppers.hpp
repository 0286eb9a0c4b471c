#pragma once
// One-step integrators behind a common interface (internal to sim). A stepper integrates one
// segment between breakpoints: restart() at the segment start forgets all history (FSAL
// derivative, Nordsieck array), step() never passes t_stop, interpolate() reads the last step.
#include <memory>
#include <string>

#include "flgrip/sim/closed_loop.hpp"
#include "flgrip/sim/scenario.hpp"

namespace flgrip::sim {

class Stepper {
 public:
  virtual ~Stepper() = default;
  /// Binds the system for the next simulation and clears counters.
  virtual void bind(const ClosedLoop& system) = 0;
  virtual void restart(double t, const State& x) = 0;
  /// One accepted step toward t_stop (lands exactly on t_stop at the end). Returns false and
  /// sets `reason` on failure.
  virtual bool step(double t_stop, std::string& reason) = 0;
  virtual double time() const = 0;
  virtual const State& state() const = 0;
  /// The state at t within the last step (dense output).
  virtual void interpolate(double t, State& x) const = 0;
  virtual std::int64_t rhs_evaluations() const = 0;
};

/// Dormand-Prince 5(4) with dense output (Boost.Odeint), on a fixed-size std::array state: no
/// allocation per step.
std::unique_ptr<Stepper> make_dopri5_stepper(const SimOptions& options);
/// Runge-Kutta-Fehlberg 7(8) (Boost.Odeint): fewest RHS evaluations at tight tolerances; log rows
/// by one extra uncontrolled step from the last step's start.
std::unique_ptr<Stepper> make_rkf78_stepper(const SimOptions& options);
/// CVODES (SUNDIALS), Adams-Moulton with Newton iteration and a dense linear solver.
std::unique_ptr<Stepper> make_cvodes_stepper(const SimOptions& options);

}  // namespace flgrip::sim

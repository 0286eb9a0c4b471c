#pragma once
// Closed-loop simulation of plant + controller + reference over [0, t_end], restarting the
// integrator at every breakpoint (trapezoid phase changes, controller sample instants) so that
// no step straddles a discontinuity of the right-hand side.
#include <memory>

#include "flgrip/sim/result.hpp"
#include "flgrip/sim/scenario.hpp"

namespace flgrip::sim {

class Stepper;

/// Reusable simulation workspace: owns the integrator memory, so one Simulator per thread runs
/// any number of scenarios without allocating (except for the optional log).
class Simulator {
 public:
  explicit Simulator(const SimOptions& options);
  ~Simulator();
  Simulator(Simulator&&) noexcept;
  Simulator& operator=(Simulator&&) noexcept;

  const SimOptions& options() const { return options_; }

  /// Simulates `scenario` (assumed valid: call Scenario::validate on user input first). Fills
  /// `log` on the output grid when options.output_dt > 0 and log != nullptr.
  SimSummary run(const Scenario& scenario, TrajectoryLog* log = nullptr);

 private:
  SimOptions options_;
  std::unique_ptr<Stepper> stepper_;
};

/// One-shot convenience: Simulator(options).run(scenario, log).
SimSummary simulate(const Scenario& scenario, const SimOptions& options,
                    TrajectoryLog* log = nullptr);

}  // namespace flgrip::sim

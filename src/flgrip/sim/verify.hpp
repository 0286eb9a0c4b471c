#pragma once
// Model and simulator self-checks on any parameter set (`flgrip verify`): each check compares two
// independent computations or a conservation law and reports the worst residual against a tolerance.
#include <cstdint>
#include <string>
#include <vector>

#include "flgrip/model/parameters.hpp"
#include "flgrip/sim/scenario.hpp"

namespace flgrip::sim {

struct CheckResult {
  std::string name;       ///< short identifier, e.g. "energy_drift"
  std::string what;       ///< one-line description of the oracle
  double residual = 0.0;  ///< worst value found (relative unless said otherwise)
  double tolerance = 0.0;
  bool passed = false;
};

struct VerifyOptions {
  int random_states = 1000;      ///< random (q, dq, ddq, tau) per algebraic check
  std::uint64_t seed = 20261213; ///< seed of the random states
};

/// Runs the checks for `scenario.plant` (and the scenario's trajectory for the simulation checks):
/// M symmetric positive definite, dM/dt - 2C skew-symmetric, inverse(forward(tau)) = tau,
/// Y pi = inverse dynamics, energy conservation at zero torque without friction, and the closed-loop
/// error against its closed form (FL-PD) and against zero (computed torque) with plant == model.
std::vector<CheckResult> verify_model(const Scenario& scenario, const VerifyOptions& options = {});

}  // namespace flgrip::sim

#pragma once
// Smooth tracking objectives and constraint samples of the continuous-time FL-PD / computed-torque
// loop, with their exact derivatives with respect to the tuning variables (the tunable quantities
// of sim/quantities.hpp: omega0_j, zeta_j, Ta and any law parameter) from CVODES forward sensitivities (docs/tuning.md, "Gradients"). The sensitivity right-hand side
// is analytic: the closed loop is evaluated once on forward-mode dual numbers, which gives
// J s_k + df/dp_k for every parameter k exactly (no difference quotients). The trapezoid's
// breakpoints Ta and Tf - Ta move with Ta; the integration restarts there and the sensitivities
// jump by (f- - f+) d(tau_b)/d(Ta).
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "flgrip/sim/dual.hpp"
#include "flgrip/sim/result.hpp"
#include "flgrip/sim/scenario.hpp"

namespace flgrip::sim {

struct Quantity;

/// The smooth evaluation differentiates with respect to tunable quantities (sim/quantities.hpp,
/// kTunable: omega0_j and zeta_j with Kp = omega0^2, Kd = 2 zeta omega0, paper eq. 29; Ta the
/// trapezoid's acceleration time with Tf fixed; a control law's own parameters), at most
/// kDualDirections (sim/dual.hpp) of them at once: one dual direction each.
inline constexpr int kMaxParameters = kDualDirections;

/// Throws InputError naming `where` unless the scenario is smooth in the parameters: a
/// continuous-time controller with a control law (any but none; no digital implementation,
/// measurement noise or quantization), no torque saturation, a trapezoidal reference.
void require_smooth(const Scenario& scenario, std::string_view where);

/// What one smooth evaluation returns; d_* hold the derivatives with respect to the parameters
/// given to SmoothEvaluator, in that order (valid when run with gradients).
struct SmoothResult {
  Status status = Status::success;
  std::string message;
  Vec2 ise = Vec2::Zero();      ///< integral of e_j^2 over [0, t_end] [rad^2 s]
  Vec2 effort = Vec2::Zero();   ///< integral of tau_j^2 over [0, t_end] [N^2 m^2 s]
  std::array<Vec2, kMaxParameters> d_ise{}, d_effort{};
  /// Constraint samples on the uniform grid t_k = k t_end / samples, k = 0..samples: tau_j(t_k)
  /// and dq_j(t_k), row-major [k][j]; derivatives [(k * 2 + j) * kMaxParameters + parameter].
  std::vector<double> sample_times, tau, dq, d_tau, d_dq;
  std::int64_t steps = 0;
  bool ok() const { return status == Status::success; }
};

/// Reusable CVODES workspace for smooth evaluations of scenarios that differ in the parameters.
/// Allocates once in the constructor; run() does not allocate.
class SmoothEvaluator {
 public:
  /// options: t_end, rtol, atol, max_steps (the integrator choice is ignored: always CVODES).
  /// parameters: the names of the tunable quantities to differentiate with respect to; an
  /// InputError "tuning: variable = x: must be one of ..." for a name that is not one, and
  /// "tuning: variables: ..." for more than kMaxParameters.
  /// samples: constraint samples per joint minus one (>= 1).
  SmoothEvaluator(const SimOptions& options, const std::vector<std::string>& parameters, int samples);
  ~SmoothEvaluator();
  SmoothEvaluator(const SmoothEvaluator&) = delete;
  SmoothEvaluator& operator=(const SmoothEvaluator&) = delete;

  /// The tunable quantities differentiated, in the order given.
  const std::vector<const Quantity*>& parameters() const { return parameters_; }

  /// Integrates `scenario` (require_smooth must hold) and, with `gradient`, the sensitivities.
  const SmoothResult& run(const Scenario& scenario, bool gradient);

 private:
  struct Impl;
  SimOptions options_;
  std::vector<const Quantity*> parameters_;
  std::unique_ptr<Impl> impl_;
  SmoothResult result_;
};

}  // namespace flgrip::sim

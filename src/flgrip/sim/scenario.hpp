#pragma once
// What to simulate (the plant, the controller with its own model, the reference) and how.
#include <cstdint>
#include <string>
#include <string_view>

#include "flgrip/control/controller.hpp"
#include "flgrip/core/enum_names.hpp"
#include "flgrip/core/types.hpp"
#include "flgrip/model/parameters.hpp"
#include "flgrip/trajectory/trajectory.hpp"

namespace flgrip::sim {

/// One closed-loop experiment. The controller never reads `plant`; it acts on controller.model.
/// The reference defaults to the paper's move; an identification experiment uses a Fourier one.
struct Scenario {
  model::Parameters plant;                 ///< the simulated ("true") gripper
  control::ControllerOptions controller;   ///< law, gains, limits and the controller's model
  trajectory::Trajectory reference =
      trajectory::TrapezoidTrajectory::from_times(Vec2(deg_to_rad(80), deg_to_rad(-30)),
                                                  Vec2(deg_to_rad(45), deg_to_rad(-45)), 6.0, 2.0);
  Vec2 initial_offset = Vec2::Zero();      ///< q(0) = q_d(0) + offset [rad]; dq(0) = 0

  /// Throws InputError naming the field (plant, controller) unless every part is valid.
  void validate() const;
};

/// dopri5: Dormand-Prince 5(4) with dense output (default); rkf78: Fehlberg 7(8), fewest RHS
/// evaluations, but its long steps make the in-step peak refinement coarser (about 1e-4 relative
/// instead of 1e-6); cvodes: SUNDIALS Adams, the reference.
enum class Integrator { dopri5, rkf78, cvodes };
inline constexpr EnumNames<Integrator, 3> kIntegratorNames{
    {{Integrator::dopri5, "dopri5"}, {Integrator::rkf78, "rkf78"}, {Integrator::cvodes, "cvodes"}}};
std::string_view to_string(Integrator integrator);
Integrator parse_integrator(std::string_view text, std::string_view where);

/// Integration and output settings (Ceres-style Options with working defaults).
struct SimOptions {
  double t_end = 8.0;                    ///< end of the simulation [s]
  Integrator integrator = Integrator::dopri5;
  double rtol = 1e-8;                    ///< relative tolerance
  double atol = 1e-10;                   ///< absolute tolerance (states are errors e [rad], de [rad/s])
  double output_dt = 0.0;                ///< spacing of logged rows [s]; 0 = no log
  std::int64_t max_steps = 1000000;      ///< per simulation, all segments together

  /// Throws InputError naming `where` and the field for invalid values.
  void validate(std::string_view where) const;
};

}  // namespace flgrip::sim

#pragma once
// Simulated identification experiments: the true plant tracks a reference under the study's
// controller (which holds its own, nominal model), and the joint angles and torques are sampled
// at a given rate with seeded Gaussian noise, optional encoder quantization and an optional
// fraction of torque outliers. Every draw is a pure function of (seed, sample, joint).
#include <cstdint>
#include <string_view>

#include "flgrip/ident/dataset.hpp"
#include "flgrip/sim/result.hpp"
#include "flgrip/sim/scenario.hpp"

namespace flgrip::ident {

struct ExperimentOptions {
  double sample_rate = 1000.0;            ///< [Hz]; samples at 0, 1/rate, ... up to t_end
  Vec2 q_noise_std = Vec2::Zero();         ///< Gaussian noise on measured angles [rad]
  Vec2 tau_noise_std = Vec2::Zero();       ///< Gaussian noise on measured torques [N m]
  double encoder_resolution = 0.0;         ///< angle quantum [rad]; 0 = none (after noise)
  double outlier_fraction = 0.0;           ///< fraction of torque samples replaced by outliers
  double outlier_scale = 20.0;             ///< outlier size in torque noise stds (random sign)
  std::uint64_t seed = 1;

  /// Throws InputError naming `where` and the field for invalid values.
  void validate(std::string_view where) const;
};

/// A simulated experiment: what was measured, and the noise-free truth at the same instants.
struct Experiment {
  Dataset measured;     ///< t, q, tau (no velocities: a real experiment measures none)
  Dataset truth;        ///< t, q, dq, ddq, tau of the simulated plant
  sim::SimSummary summary;  ///< the simulation; measured/truth are empty unless summary.ok()
};

/// Simulates `scenario` over [0, sim_options.t_end] and samples it (sim_options.output_dt is
/// replaced by 1 / sample_rate). A failed simulation is returned in `summary`, not thrown.
Experiment simulate_experiment(const sim::Scenario& scenario, sim::SimOptions sim_options,
                               const ExperimentOptions& options);

/// What the sensors report for `truth` (t, q, tau; dq and ddq are not measured): the noise,
/// quantization and outliers of `options`, drawn with `seed`. The simulation is deterministic,
/// so repetitions of an experiment simulate once and call this with different seeds.
Dataset measure(const Dataset& truth, const ExperimentOptions& options, std::uint64_t seed);

}  // namespace flgrip::ident

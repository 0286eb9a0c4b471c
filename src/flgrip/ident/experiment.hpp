#pragma once
// Simulated identification experiments: the true plant tracks a reference under the study's
// controller (which holds its own, nominal model). Every draw is a pure function of (seed, sample,
// joint).
//
// Continuous-time controller: the joint angles and torques are sampled at a given rate with seeded
// Gaussian noise, optional encoder quantization (with a count-grid offset drawn from the seed) and
// an optional fraction of torque outliers.
//
// Digital controller (the rig, ident/chain.hpp): the log is the controller's own, one row per
// sample t_k = k Ts: the encoder reading it used and the command it computed (exact). The encoder
// is the controller's (resolution, rounding) with a count-grid offset drawn from the seed, unknown
// to the estimators; tau_noise_std is the actuator's error (applied = command + noise, held over
// the sample), and the controller's angle noise is drawn from the seed too.
#include <cstdint>
#include <string_view>

#include "flgrip/ident/chain.hpp"
#include "flgrip/ident/dataset.hpp"
#include "flgrip/sim/result.hpp"
#include "flgrip/sim/scenario.hpp"

namespace flgrip::ident {

struct ExperimentOptions {
  double sample_rate = 1000.0;            ///< [Hz]; samples at 0, 1/rate, ... up to t_end
  Vec2 q_noise_std = Vec2::Zero();         ///< Gaussian noise on measured angles [rad]
  /// Gaussian noise on measured torques [N m]; under a digital controller the actuator's error.
  Vec2 tau_noise_std = Vec2::Zero();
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
  /// t, q, dq, ddq, tau of the simulated plant (digital: tau is the torque acting over
  /// [t_k, t_(k+1)), actuator error included)
  Dataset truth;
  MeasurementChain chain;   ///< how `measured` was logged
  Vec2 encoder_offset = Vec2::Zero();  ///< the count-grid offset drawn (digital) [counts]
  sim::SimSummary summary;  ///< the simulation; measured/truth are empty unless summary.ok()
};

/// True when `scenario`'s experiment is logged by a digital controller (ident/chain.hpp).
bool is_digital_experiment(const sim::Scenario& scenario);

/// Throws InputError naming `where` and the field unless `options` fit `scenario`: a digital
/// experiment logs at the controller's rate (sample_rate = 1 / sample_period), with the
/// controller's encoder (encoder_resolution 0 or the controller's), no angle noise of its own (the
/// controller's noise_std is the reading's) and no torque outliers (the command is exact).
void check_experiment(const sim::Scenario& scenario, const ExperimentOptions& options, std::string_view where);

/// Simulates `scenario` over [0, sim_options.t_end] and samples it (sim_options.output_dt is
/// replaced by 1 / sample_rate); a digital experiment is simulated with the noise, actuator error
/// and encoder offset drawn from options.seed. A failed simulation is returned in `summary`, not
/// thrown; invalid combinations throw as check_experiment.
Experiment simulate_experiment(const sim::Scenario& scenario, sim::SimOptions sim_options,
                               const ExperimentOptions& options);

/// The count-grid offset of an encoder drawn from `seed` [counts, uniform in [-1/2, 1/2) per joint]:
/// the reading of angle q is r round(q / r + o) (measure) or the controller's r R(q / r + o).
Vec2 encoder_offset(std::uint64_t seed);

/// What the sensors report for `truth` (t, q, tau; dq and ddq are not measured): the noise,
/// quantization (with the grid offset encoder_offset(seed), unknown to the estimators) and
/// outliers of `options`, drawn with `seed`. The simulation is deterministic,
/// so repetitions of an experiment simulate once and call this with different seeds.
Dataset measure(const Dataset& truth, const ExperimentOptions& options, std::uint64_t seed);

}  // namespace flgrip::ident

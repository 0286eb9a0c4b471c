#pragma once
// Validation of the identification pipeline by repetition: the same (deterministic) experiment
// measured R times with independent noise, each identified, then bias, empirical and reported
// standard deviations, the Cramer-Rao bound and the coverage of the 95 % intervals side by side.
// Repetition r draws its noise from repetition_seed(seed, r), so any one repetition can be replayed
// alone and the summary is bit-identical for any number of threads.
#include <cstdint>
#include <limits>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "flgrip/ident/dataset.hpp"
#include "flgrip/ident/experiment.hpp"
#include "flgrip/ident/identify.hpp"
#include "flgrip/model/parameters.hpp"

namespace flgrip::ident {

/// How many repetitions, their seeds and the threads that run them.
struct RepetitionOptions {
  int repetitions = 1000;   ///< R >= 2
  std::uint64_t seed = 1;   ///< base seed; repetition r measures with repetition_seed(seed, r)
  int threads = 0;          ///< worker threads, 0 = std::thread::hardware_concurrency()
  /// Hand the truth's dq and ddq to identify() (the torque-noise-only study: exact derivatives,
  /// no filter); when false, identify() estimates them from the measured angles.
  bool true_derivatives = false;

  /// Throws InputError naming `where` and the field unless repetitions >= 2 and
  /// 0 <= threads <= 1024.
  void validate(std::string_view where) const;
};

/// The noise seed of repetition r: a pure function of (seed, r), distinct for distinct pairs
/// with overwhelming probability (counter-based, CounterRng).
std::uint64_t repetition_seed(std::uint64_t seed, int r);

/// Statistics of one estimated parameter over the successful repetitions [SI units of it].
struct ParameterStatistics {
  std::string name;                ///< as parameter_names()
  double truth = 0.0;              ///< the true value
  double mean = 0.0;               ///< mean of the estimates
  double bias = 0.0;               ///< mean - truth
  double relative_bias = 0.0;      ///< bias / |truth| (NaN when truth == 0)
  double empirical_std = 0.0;      ///< sample std of the estimates (n - 1 normalization)
  double mean_reported_std = 0.0;  ///< root mean square of the reported stds, sqrt(mean var)
  double crb_std = 0.0;            ///< sqrt of the Cramer-Rao bound's diagonal entry
  double coverage95 = 0.0;         ///< fraction of reported 95 % intervals holding the truth
  /// Wilson score 95 % interval of coverage95 (the Monte-Carlo uncertainty of the coverage).
  double coverage_low = 0.0, coverage_high = 0.0;
};

/// What repeat_identification returns.
struct RepetitionSummary {
  int repetitions = 0;   ///< R requested
  int failures = 0;      ///< repetitions whose identify() was not ok (or threw)
  /// Failure counts by reason: to_string(IdentificationStatus) or "exception: <what>".
  std::map<std::string, int> failure_reasons;
  int first_failure = -1;  ///< index r of the first failed repetition (replay it), -1 if none
  std::vector<ParameterStatistics> parameters;  ///< parameter_names order; NaN if none succeeded
  /// The estimates (parameter_names order) of each successful repetition, in index order.
  std::vector<Eigen::VectorXd> estimates;
  /// Cramer-Rao bound (p x p, SI) on the noise-free truth at the true parameters.
  Eigen::MatrixXd crb;
  double mean_residual_std = 0.0;  ///< mean NLS residual std in units of tau_std (~1 if honest)
  /// Fraction of the repetitions whose joint 95 % region (joint_region.hpp: d^T Cov^-1 d <=
  /// chi2_p(0.95) with their reported covariance, d = G (pi(x) - pi(theta_hat)) the distance in the
  /// coordinates in which the model is linear) holds the truth; with its Wilson interval.
  double joint_coverage95 = std::numeric_limits<double>::quiet_NaN(), joint_coverage_low = joint_coverage95,
         joint_coverage_high = joint_coverage95;
  double time_s = 0.0;             ///< wall time of the whole call [s]
  int threads_used = 1;
};

/// Runs R = repetition.repetitions times: measure(truth, sensors, repetition_seed(seed, r)) (plus
/// the truth's derivatives when repetition.true_derivatives; sensors.seed is not used), then
/// identify(.., options); spread
/// over threads by flgrip::parallel_for (core/parallel.hpp) with each outcome written at its
/// index r, so the summary is bit-identical for any thread count. `truth` is the noise-free experiment (t, q, dq, ddq, tau,
/// e.g. Experiment::truth); the Cramer-Rao bound is computed on it (true q, dq, ddq, the
/// samples identify() fits: the filter interior when derivatives are estimated) at
/// `true_parameters` with options.noise, so it accounts for torque noise only. Throws InputError
/// for invalid options, sensors, parameters or a truth without dq/ddq (before any thread starts);
/// a failure or an exception inside one repetition is counted with its reason, never thrown.
RepetitionSummary repeat_identification(const Dataset& truth, const model::Parameters& true_parameters,
                                        const ExperimentOptions& sensors,
                                        const IdentificationOptions& options,
                                        const RepetitionOptions& repetition);

/// The Cramer-Rao bound (p x p, SI, parameter_names(unknowns) order) of simulated experiment `ex`
/// of `scenario` with `sensors`: for a digital experiment the linearized chain's
/// (chain_bound.hpp: the encoder as uniform noise r^2/12 plus the controller's angle noise, the
/// actuator's error sensors.tau_noise_std, the hold), else torque noise only on the truth's exact
/// q, dq, ddq (cramer_rao_bound with `noise`). NaN entries when the chain's filter fails.
Eigen::MatrixXd experiment_bound(const sim::Scenario& scenario, const ExperimentOptions& sensors, const Experiment& ex,
                                 const Unknowns& unknowns, const NoiseModel& noise);

/// As above, for an experiment whose noise acts inside the closed loop (a digital controller:
/// the encoder's grid offset, the actuator's error, the controller's angle noise): repetition r
/// simulates simulate_experiment(scenario, sim_options, sensors with seed repetition_seed(seed, r))
/// and identifies it with options.chain set to the experiment's chain. A failed simulation is
/// counted as "simulation: <status>". The bound is experiment_bound on repetition 0's motion.
RepetitionSummary repeat_identification(const sim::Scenario& scenario, const sim::SimOptions& sim_options,
                                        const ExperimentOptions& sensors, const IdentificationOptions& options,
                                        const RepetitionOptions& repetition);

}  // namespace flgrip::ident

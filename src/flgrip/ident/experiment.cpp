#include "flgrip/ident/experiment.hpp"

#include <cmath>

#include "flgrip/core/error.hpp"
#include "flgrip/core/random.hpp"
#include "flgrip/sim/simulate.hpp"

namespace flgrip::ident {
namespace {
// Independent random streams of an experiment (CounterRng stream ids).
constexpr std::uint64_t kAngleNoise = 1, kTorqueNoise = 2, kOutlierPick = 3, kOutlierSign = 4;
}  // namespace

void ExperimentOptions::validate(std::string_view where) const {
  require(std::isfinite(sample_rate) && sample_rate > 0.0, where, "sample_rate", sample_rate,
          "must be a finite number > 0 Hz");
  for (int i = 0; i < 2; ++i) {
    const std::string n = std::to_string(i + 1);
    require(std::isfinite(q_noise_std[i]) && q_noise_std[i] >= 0.0, where, "q" + n + "_noise_std",
            q_noise_std[i], "must be a finite number >= 0");
    require(std::isfinite(tau_noise_std[i]) && tau_noise_std[i] >= 0.0, where, "tau" + n + "_noise_std",
            tau_noise_std[i], "must be a finite number >= 0");
  }
  require(std::isfinite(encoder_resolution) && encoder_resolution >= 0.0, where, "encoder_resolution",
          encoder_resolution, "must be a finite number >= 0");
  require(std::isfinite(outlier_fraction) && outlier_fraction >= 0.0 && outlier_fraction < 0.5, where,
          "outlier_fraction", outlier_fraction, "must be in [0, 0.5)");
  require(std::isfinite(outlier_scale) && outlier_scale >= 0.0, where, "outlier_scale", outlier_scale,
          "must be a finite number >= 0");
}

Dataset measure(const Dataset& truth, const ExperimentOptions& options, std::uint64_t seed) {
  const CounterRng angle_noise(seed, kAngleNoise), torque_noise(seed, kTorqueNoise),
      outlier_pick(seed, kOutlierPick), outlier_sign(seed, kOutlierSign);
  const std::size_t n = truth.size();
  Dataset measured;
  measured.t = truth.t;
  measured.q.resize(n);
  measured.tau.resize(n);
  const double r = options.encoder_resolution;
  for (std::size_t k = 0; k < n; ++k) {
    Vec2 q = truth.q[k], tau = truth.tau[k];
    for (int j = 0; j < 2; ++j) {
      const std::uint64_t index = 2 * k + static_cast<std::uint64_t>(j);
      q[j] += options.q_noise_std[j] * angle_noise.normal(index);
      if (r > 0.0) q[j] = r * std::round(q[j] / r);
      tau[j] += options.tau_noise_std[j] * torque_noise.normal(index);
      if (options.outlier_fraction > 0.0 && outlier_pick.uniform(index) < options.outlier_fraction)
        tau[j] += (outlier_sign.uniform(index) < 0.5 ? -1.0 : 1.0) * options.outlier_scale * options.tau_noise_std[j];
    }
    measured.q[k] = q;
    measured.tau[k] = tau;
  }
  return measured;
}

Experiment simulate_experiment(const sim::Scenario& scenario, sim::SimOptions sim_options,
                               const ExperimentOptions& options) {
  sim_options.output_dt = 1.0 / options.sample_rate;
  sim::TrajectoryLog log;
  Experiment ex;
  ex.summary = sim::simulate(scenario, sim_options, &log);
  if (!ex.summary.ok()) return ex;
  const std::size_t n = log.rows.size();
  Dataset& truth = ex.truth;
  truth.t.reserve(n);
  truth.q.reserve(n);
  truth.dq.reserve(n);
  truth.ddq.reserve(n);
  truth.tau.reserve(n);
  for (const sim::LogRow& row : log.rows) {
    truth.t.push_back(row.t);
    truth.q.push_back(row.q);
    truth.dq.push_back(row.dq);
    truth.ddq.push_back(row.ddq);
    truth.tau.push_back(row.tau);
  }
  ex.measured = measure(truth, options, options.seed);
  return ex;
}

}  // namespace flgrip::ident

#include "flgrip/ident/experiment.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "flgrip/core/error.hpp"
#include "flgrip/core/random.hpp"
#include "flgrip/sim/simulate.hpp"

namespace flgrip::ident {
namespace {
// Independent random streams of an experiment (CounterRng stream ids).
constexpr std::uint64_t kAngleNoise = 1, kTorqueNoise = 2, kOutlierPick = 3, kOutlierSign = 4,
                        kEncoderOffset = 5, kControllerNoise = 6;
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

Vec2 encoder_offset(std::uint64_t seed) {
  const CounterRng offset(seed, kEncoderOffset);
  return Vec2(offset.uniform(0) - 0.5, offset.uniform(1) - 0.5);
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
  const Vec2 o = encoder_offset(seed);
  for (std::size_t k = 0; k < n; ++k) {
    Vec2 q = truth.q[k], tau = truth.tau[k];
    for (int j = 0; j < 2; ++j) {
      const std::uint64_t index = 2 * k + static_cast<std::uint64_t>(j);
      q[j] += options.q_noise_std[j] * angle_noise.normal(index);
      if (r > 0.0) q[j] = r * std::round(q[j] / r + o[j]);
      tau[j] += options.tau_noise_std[j] * torque_noise.normal(index);
      if (options.outlier_fraction > 0.0 && outlier_pick.uniform(index) < options.outlier_fraction)
        tau[j] += (outlier_sign.uniform(index) < 0.5 ? -1.0 : 1.0) * options.outlier_scale * options.tau_noise_std[j];
    }
    measured.q[k] = q;
    measured.tau[k] = tau;
  }
  return measured;
}

bool is_digital_experiment(const sim::Scenario& scenario) {
  return scenario.controller.digital.enabled() && scenario.controller.law != control::ControlLaw::none;
}

void check_experiment(const sim::Scenario& scenario, const ExperimentOptions& options, std::string_view where) {
  options.validate(where);
  if (!is_digital_experiment(scenario)) return;
  const control::DigitalOptions& d = scenario.controller.digital;
  const std::string rate = format_number(1.0 / d.sample_period);
  require(std::abs(options.sample_rate * d.sample_period - 1.0) <= 1e-9, where, "sample_rate", options.sample_rate,
          "must be the digital controller's rate 1 / sample_period = " + rate + " Hz (its log is the experiment)");
  require(options.encoder_resolution == 0.0 || options.encoder_resolution == d.encoder_resolution, where,
          "encoder_resolution", options.encoder_resolution,
          "must be 0 or the controller's encoder_resolution = " + format_number(d.encoder_resolution) +
              " rad: a digital controller logs its own readings");
  for (int j = 0; j < 2; ++j) {
    const std::string field = j == 0 ? "q1_noise_std" : "q2_noise_std";
    require(options.q_noise_std[j] == 0.0, where, field, options.q_noise_std[j],
            "must be 0 under a digital controller, which logs its own readings (set the controller's noise_std)");
  }
  require(options.outlier_fraction == 0.0, where, "outlier_fraction", options.outlier_fraction,
          "must be 0 under a digital controller, whose logged command is exact");
}

namespace {

Experiment simulate_digital(sim::Scenario scenario, sim::SimOptions sim_options, const ExperimentOptions& options) {
  control::DigitalOptions& d = scenario.controller.digital;
  if (d.encoder_resolution > 0.0) d.encoder_offset = encoder_offset(options.seed);
  d.actuator_noise_std = options.tau_noise_std;
  d.noise_seed = CounterRng(options.seed, kControllerNoise).bits(0);
  sim_options.output_dt = d.sample_period;
  sim::TrajectoryLog log;
  Experiment ex;
  ex.encoder_offset = d.encoder_offset;
  ex.chain = {d.sample_period, d.delay_samples, d.encoder_resolution, d.encoder_rounding, TorqueSignal::command};
  ex.summary = sim::simulate(scenario, sim_options, &log);
  if (!ex.summary.ok()) return ex;
  // One row per sample; the log's rows lie on the same grid (the last, at t_end, has no sample).
  const std::size_t n = std::min(log.samples.size(), log.rows.size());
  Dataset& truth = ex.truth;
  Dataset& measured = ex.measured;
  for (Dataset* set : {&truth, &measured}) {
    set->t.reserve(n);
    set->q.reserve(n);
    set->tau.reserve(n);
  }
  truth.dq.reserve(n);
  truth.ddq.reserve(n);
  for (std::size_t k = 0; k < n; ++k) {
    const sim::LogRow& row = log.rows[k];
    const sim::SampleRow& sample = log.samples[k];
    truth.t.push_back(sample.t);
    truth.q.push_back(row.q);
    truth.dq.push_back(row.dq);
    truth.ddq.push_back(row.ddq);
    truth.tau.push_back(sample.applied);
    measured.t.push_back(sample.t);
    measured.q.push_back(sample.reading);
    measured.tau.push_back(sample.command);
  }
  return ex;
}

}  // namespace

Experiment simulate_experiment(const sim::Scenario& scenario, sim::SimOptions sim_options,
                               const ExperimentOptions& options) {
  check_experiment(scenario, options, "experiment");
  if (is_digital_experiment(scenario)) return simulate_digital(scenario, sim_options, options);
  sim_options.output_dt = 1.0 / options.sample_rate;
  sim::TrajectoryLog log;
  Experiment ex;
  ex.chain.encoder_resolution = options.encoder_resolution;  // measure() rounds the sampled angles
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

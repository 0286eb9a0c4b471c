#include "flgrip/ident/repetition.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <optional>
#include <utility>

#include <Eigen/Cholesky>
#include <boost/math/distributions/chi_squared.hpp>

#include "flgrip/core/error.hpp"
#include "flgrip/core/parallel.hpp"
#include "flgrip/core/statistics.hpp"
#include "flgrip/core/random.hpp"
#include "flgrip/ident/chain_bound.hpp"
#include "flgrip/ident/joint_region.hpp"
#include "flgrip/ident/nonlinear_ls.hpp"

namespace flgrip::ident {
namespace {

constexpr std::string_view kWhere = "repeat_identification";
constexpr std::uint64_t kRepetitionStream = 0x5265706574ULL;  // "Repet": stream of the seeds
constexpr int kMaxThreads = 1024;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// What one repetition leaves behind (small: the full IdentificationResult holds the data).
struct Outcome {
  bool ok = false;
  std::string reason;  // failure key when !ok
  Eigen::VectorXd value, std, lower, upper;
  JointRegion region;  // the joint 95 % region (joint_region.hpp)
  double residual_std = 0.0;
};

/// Identifies one repetition's data; catches everything (nothing may escape a worker thread).
template <class Measure>
Outcome run_one(const Measure& measure_repetition, const IdentificationOptions& options, int r) {
  Outcome out;
  try {
    IdentificationOptions o = options;
    const std::optional<Dataset> measured = measure_repetition(r, o, out.reason);
    if (!measured) return out;
    const IdentificationResult id = identify(*measured, o);
    out.ok = id.ok;
    if (!id.ok) {
      out.reason = std::string(to_string(id.status));
      return out;
    }
    const auto p = static_cast<Eigen::Index>(id.nls.estimates.size());
    out.value.resize(p);
    out.std.resize(p);
    out.lower.resize(p);
    out.upper.resize(p);
    for (Eigen::Index i = 0; i < p; ++i) {
      const ParameterEstimate& e = id.nls.estimates[static_cast<std::size_t>(i)];
      out.value[i] = e.value;
      out.std[i] = e.std;
      out.lower[i] = e.lower95;
      out.upper[i] = e.upper95;
    }
    // The region with the fit's own weights: the parallel filter's are estimated from its residuals.
    const NoiseModel& weights = o.derivative_filter == DerivativeFilter::parallel ? id.estimated_noise : o.noise;
    out.region = joint_region(id.fit, id.nls, o.unknowns, weights);
    out.residual_std = id.nls.residual_std;
  } catch (const std::exception& e) {
    out.ok = false;
    out.reason = std::string("exception: ") + e.what();
  } catch (...) {
    out.ok = false;
    out.reason = "exception: unknown";
  }
  return out;
}

/// True when theta lies in the repetition's joint 95 % region (JointRegion: the covariance's
/// ellipsoid in the coordinates in which the model is linear); false when it holds nothing.
bool in_joint_region(const Outcome& o, const model::Parameters& theta, double chi2) {
  return o.region.distance2(theta) <= chi2;
}

/// Runs the repetitions and reduces them in index order (independent of which thread ran what).
template <class Measure>
RepetitionSummary run_repetitions(const Measure& measure_repetition, const model::Parameters& true_parameters,
                                  const IdentificationOptions& options, const RepetitionOptions& repetition,
                                  Eigen::MatrixXd crb, std::chrono::steady_clock::time_point t0) {
  RepetitionSummary summary;
  summary.repetitions = repetition.repetitions;
  summary.crb = std::move(crb);
  const int R = repetition.repetitions;
  std::vector<Outcome> outcomes(static_cast<std::size_t>(R));
  summary.threads_used = parallel_for(outcomes.size(), repetition.threads, [&](std::size_t r, int) {
    outcomes[r] = run_one(measure_repetition, options, static_cast<int>(r));
  });

  const std::vector<std::string> names = parameter_names(options.unknowns);
  const Eigen::VectorXd theta = parameter_values(true_parameters, options.unknowns);
  const auto p = static_cast<Eigen::Index>(names.size());
  const double chi2 = boost::math::quantile(boost::math::chi_squared(static_cast<double>(p)), 0.95);
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(p), sum_var = Eigen::VectorXd::Zero(p);
  Eigen::VectorXi covered = Eigen::VectorXi::Zero(p);
  std::size_t jointly_covered = 0;
  double sum_residual_std = 0.0;
  for (int r = 0; r < R; ++r) {
    const Outcome& o = outcomes[static_cast<std::size_t>(r)];
    if (!o.ok) {
      ++summary.failures;
      ++summary.failure_reasons[o.reason];
      if (summary.first_failure < 0) summary.first_failure = r;
      continue;
    }
    summary.estimates.push_back(o.value);
    sum += o.value;
    sum_var += o.std.cwiseAbs2();
    for (Eigen::Index i = 0; i < p; ++i) {
      covered[i] += (o.lower[i] <= theta[i] && theta[i] <= o.upper[i]) ? 1 : 0;
    }
    jointly_covered += in_joint_region(o, true_parameters, chi2) ? 1 : 0;
    sum_residual_std += o.residual_std;
  }
  const int ok = static_cast<int>(summary.estimates.size());
  const Eigen::VectorXd mean = ok > 0 ? Eigen::VectorXd(sum / ok) : Eigen::VectorXd::Constant(p, kNaN);
  Eigen::VectorXd sum_sq = Eigen::VectorXd::Zero(p);
  for (const Eigen::VectorXd& v : summary.estimates) sum_sq += (v - mean).cwiseAbs2();
  summary.mean_residual_std = ok > 0 ? sum_residual_std / ok : kNaN;
  for (Eigen::Index i = 0; i < p; ++i) {
    ParameterStatistics s;
    s.name = names[static_cast<std::size_t>(i)];
    s.truth = theta[i];
    s.mean = mean[i];
    s.bias = mean[i] - theta[i];
    s.relative_bias = theta[i] != 0.0 ? s.bias / std::abs(theta[i]) : kNaN;
    s.empirical_std = ok > 1 ? std::sqrt(sum_sq[i] / (ok - 1)) : kNaN;
    s.mean_reported_std = ok > 0 ? std::sqrt(sum_var[i] / ok) : kNaN;
    s.crb_std = std::sqrt(std::max(0.0, summary.crb(i, i)));
    s.coverage95 = ok > 0 ? static_cast<double>(covered[i]) / ok : kNaN;
    const Interval coverage = wilson_interval(static_cast<std::size_t>(covered[i]), static_cast<std::size_t>(ok), 0.95, kWhere);
    s.coverage_low = coverage.low;
    s.coverage_high = coverage.high;
    summary.parameters.push_back(std::move(s));
  }
  summary.joint_coverage95 = ok > 0 ? static_cast<double>(jointly_covered) / ok : kNaN;
  const Interval joint = wilson_interval(jointly_covered, static_cast<std::size_t>(ok), 0.95, kWhere);
  summary.joint_coverage_low = joint.low;
  summary.joint_coverage_high = joint.high;
  summary.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return summary;
}

/// The bound on the samples identify() will fit (all, or the filter's centred interior) of the
/// noise-free `truth`; filtering it also checks the sampling before any thread starts.
Eigen::MatrixXd truth_bound(const Dataset& truth, const model::Parameters& true_parameters,
                            const IdentificationOptions& options, bool true_derivatives) {
  std::size_t first = 0, last = truth.size() - 1;
  if (!true_derivatives) {
    const DerivativeEstimate d = savitzky_golay(truth.t, truth.q, options.filter);
    first = d.first;
    last = d.last;
  }
  const auto b = static_cast<std::ptrdiff_t>(first), e = static_cast<std::ptrdiff_t>(last) + 1;
  const auto slice = [&](const std::vector<Vec2>& v) { return std::vector(v.begin() + b, v.begin() + e); };
  const FitData exact{slice(truth.q), slice(truth.dq), slice(truth.ddq), slice(truth.tau)};
  return cramer_rao_bound(exact, true_parameters, options.unknowns, options.noise);
}

}  // namespace

void RepetitionOptions::validate(std::string_view where) const {
  require(repetitions >= 2, where, "repetitions", repetitions, "must be >= 2 (for a std)");
  require(threads >= 0 && threads <= kMaxThreads, where, "threads", threads,
          "must be in [0, " + std::to_string(kMaxThreads) + "] (0 = hardware concurrency)");
}

std::uint64_t repetition_seed(std::uint64_t seed, int r) {
  return CounterRng(seed, kRepetitionStream).bits(static_cast<std::uint64_t>(r));
}

RepetitionSummary repeat_identification(const Dataset& truth, const model::Parameters& true_parameters,
                                        const ExperimentOptions& sensors,
                                        const IdentificationOptions& options,
                                        const RepetitionOptions& repetition) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::string where(kWhere);
  repetition.validate(kWhere);
  sensors.validate(where + ": sensors");
  options.validate(where + ": identification");
  true_parameters.validate(where + ": true parameters");
  const double n = static_cast<double>(truth.size());
  require(truth.has_velocities() && truth.dq.size() == truth.size(), kWhere, "truth.dq.size()",
          static_cast<double>(truth.dq.size()),
          "must equal truth.t.size() = " + format_number(n) + " (the noise-free experiment)");
  require(truth.has_accelerations() && truth.ddq.size() == truth.size(), kWhere,
          "truth.ddq.size()", static_cast<double>(truth.ddq.size()),
          "must equal truth.t.size() = " + format_number(n) + " (the noise-free experiment)");
  require(truth.q.size() == truth.size() && truth.tau.size() == truth.size(), kWhere,
          "truth.q.size()", static_cast<double>(truth.q.size()),
          "must equal truth.t.size() = truth.tau.size() = " + format_number(n));

  const auto measure_repetition = [&](int r, IdentificationOptions&, std::string&) -> std::optional<Dataset> {
    Dataset measured = measure(truth, sensors, repetition_seed(repetition.seed, r));
    if (repetition.true_derivatives) {
      measured.dq = truth.dq;
      measured.ddq = truth.ddq;
    }
    return measured;
  };
  return run_repetitions(measure_repetition, true_parameters, options, repetition,
                         truth_bound(truth, true_parameters, options, repetition.true_derivatives), t0);
}

Eigen::MatrixXd experiment_bound(const sim::Scenario& scenario, const ExperimentOptions& sensors, const Experiment& ex,
                                 const Unknowns& unknowns, const NoiseModel& noise) {
  const Dataset& t = ex.truth;
  const control::DigitalOptions& d = scenario.controller.digital;
  // A chain without noise on some joint (exact angles, exact actuator) has no bound of its own: the
  // noise model's torque-only bound stands for it.
  bool noisy = true;
  for (int j = 0; j < 2; ++j) noisy = noisy && (d.encoder_resolution > 0.0 || d.noise_std > 0.0 || sensors.tau_noise_std[j] > 0.0);
  if (!is_digital_experiment(scenario) || !noisy)
    return cramer_rao_bound(FitData{t.q, t.dq, t.ddq, t.tau}, scenario.plant, unknowns, noise);
  // The torque acting on [t_k, t_(k+1)) without the actuator's error: the logged command, delayed.
  const std::size_t delay = static_cast<std::size_t>(d.delay_samples);
  std::vector<Vec2> applied(t.size());
  for (std::size_t k = 0; k < t.size(); ++k) applied[k] = k >= delay ? ex.measured.tau[k - delay] : t.tau[k];
  const ChainInformation info =
      chain_information(scenario.plant, unknowns, d.sample_period, t.q, t.dq, applied,
                        ChainNoise::of(d.encoder_resolution, Vec2::Constant(d.noise_std), sensors.tau_noise_std));
  if (!info.ok) return Eigen::MatrixXd::Constant(unknowns.count(), unknowns.count(), kNaN);
  return info.bound.covariance();
}

RepetitionSummary repeat_identification(const sim::Scenario& scenario, const sim::SimOptions& sim_options,
                                        const ExperimentOptions& sensors, const IdentificationOptions& options,
                                        const RepetitionOptions& repetition) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::string where(kWhere);
  repetition.validate(kWhere);
  check_experiment(scenario, sensors, where + ": sensors");
  options.validate(where + ": identification");
  scenario.plant.validate(where + ": true parameters");
  const auto experiment = [&](int r) {
    ExperimentOptions o = sensors;
    o.seed = repetition_seed(repetition.seed, r);
    return simulate_experiment(scenario, sim_options, o);
  };
  // The bound on repetition 0's noise-free motion (each repetition's differs by its noise).
  const Experiment first = experiment(0);
  Eigen::MatrixXd crb;
  if (first.summary.ok()) crb = experiment_bound(scenario, sensors, first, options.unknowns, options.noise);
  else crb = Eigen::MatrixXd::Constant(options.unknowns.count(), options.unknowns.count(), kNaN);
  const auto measure_repetition = [&](int r, IdentificationOptions& o, std::string& reason) -> std::optional<Dataset> {
    Experiment ex = experiment(r);
    if (!ex.summary.ok()) {
      reason = "simulation: " + std::string(sim::to_string(ex.summary.status));
      return std::nullopt;
    }
    o.chain = ex.chain;
    if (repetition.true_derivatives) {
      ex.measured.dq = ex.truth.dq;
      ex.measured.ddq = ex.truth.ddq;
    }
    return std::move(ex.measured);
  };
  return run_repetitions(measure_repetition, scenario.plant, options, repetition, std::move(crb), t0);
}

}  // namespace flgrip::ident

#include "flgrip/ident/instrumental.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/LU>

#include "flgrip/core/error.hpp"
#include "flgrip/core/format.hpp"
#include "flgrip/ident/parallel_filter.hpp"
#include "flgrip/model/dynamics.hpp"
#include "flgrip/sim/simulate.hpp"

namespace flgrip::ident {
namespace {

constexpr std::string_view kWhere = "identify_iv";
constexpr int kMaxIterations = 20;
constexpr int kNewtonSteps = 20;          // inner Newton steps on pi's nonlinearity, instruments fixed
constexpr double kNewtonTolerance = 1e-12;  // relative step that ends them

void set_values(model::Parameters& p, const Unknowns& unknowns, const Eigen::VectorXd& theta) {
  const std::vector<std::string> names = parameter_names(unknowns);
  for (std::size_t i = 0; i < names.size(); ++i) {
    const model::ParameterField* f = model::find_parameter_field(names[i]);
    FLGRIP_DEMAND(f != nullptr);
    f->field(p) = theta[static_cast<Eigen::Index>(i)];
  }
}

// The noise-free closed loop of the experiment with `plant` as the plant: angles at the data's rows.
sim::SimSummary simulate_instruments(const sim::Scenario& scenario, const sim::SimOptions& sim_options,
                                     const model::Parameters& plant, const Dataset& data, Dataset* out) {
  sim::Scenario sc = scenario;
  sc.plant = plant;
  control::DigitalOptions& d = sc.controller.digital;
  d.encoder_resolution = 0.0;
  d.encoder_offset = Vec2::Zero();
  d.noise_std = 0.0;
  d.actuator_noise_std = Vec2::Zero();
  const std::size_t n = data.size();
  const double dt = (data.t.back() - data.t.front()) / static_cast<double>(n - 1);
  sim::SimOptions so = sim_options;
  so.output_dt = dt;
  so.t_end = (data.t.back() - data.t.front()) + 0.5 * dt;
  sim::TrajectoryLog log;
  sim::SimSummary summary = sim::simulate(sc, so, &log);
  if (!summary.ok()) return summary;
  if (log.rows.size() < n) {
    summary.status = sim::Status::integrator_failure;
    summary.message = "the simulation logged " + std::to_string(log.rows.size()) + " rows for " + std::to_string(n) +
                      " data rows";
    return summary;
  }
  out->t = data.t;
  out->q.resize(n);
  out->tau.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    out->q[k] = log.rows[k].q;
    out->tau[k] = log.rows[k].tau;  // not used: only the instruments' regressor is
  }
  return summary;
}

}  // namespace

void InstrumentalOptions::validate(std::string_view where) const {
  require(max_iterations >= 1 && max_iterations <= kMaxIterations, where, "max_iterations", max_iterations,
          "must be in 1.." + std::to_string(kMaxIterations));
  require(std::isfinite(tolerance) && tolerance > 0.0, where, "tolerance", tolerance, "must be a finite number > 0");
}

InstrumentalResult identify_iv(const Dataset& data, const IdentificationOptions& options, const sim::Scenario& scenario,
                               const sim::SimOptions& sim_options, const IdentificationResult& first,
                               const InstrumentalOptions& iv_options) {
  options.validate(kWhere);
  iv_options.validate(kWhere);
  if (options.derivative_filter != DerivativeFilter::parallel)
    throw InputError(std::string(kWhere) + ": derivative_filter = " +
                     std::string(enum_name(kDerivativeFilterNames, options.derivative_filter, "unknown")) +
                     ": must be parallel (the instruments are the parallel-filtered regressor of a simulation)");
  InstrumentalResult result;
  const Unknowns& unknowns = options.unknowns;
  const int p = unknowns.count();
  if (!first.ok || first.nls.estimates.size() != static_cast<std::size_t>(p)) {
    result.message = "the parallel filter's fit, the start, failed: " + first.message;
    return result;
  }
  const ParallelFilterResult filtered = parallel_filter(data, options.chain, options.parallel, kWhere);
  const FitData& fit = filtered.fit;
  const std::size_t n = fit.size();
  const NoiseModel& noise = first.estimated_noise;
  const Eigen::Vector2d w = noise.tau_std.cwiseInverse();
  const double g = options.known.g, v = options.known.coulomb_velocity;
  std::vector<model::RegressorMatrix> Phi(n), Z(n);
  for (std::size_t k = 0; k < n; ++k) Phi[k] = model::regressor(g, v, fit.q[k], fit.dq[k], fit.ddq[k]);

  MeasurementChain exact = options.chain;  // the simulation's angles are exact: no reading offset
  exact.encoder_resolution = 0.0;
  model::Parameters estimate = first.nls.parameters;
  Eigen::VectorXd theta = parameter_values(estimate, unknowns);
  Eigen::VectorXd scale(p);
  for (int i = 0; i < p; ++i) scale[i] = first.nls.estimates[static_cast<std::size_t>(i)].std;
  Eigen::MatrixXd H_inv;
  for (int it = 0; it < iv_options.max_iterations; ++it) {
    Dataset simulated;
    result.simulation = simulate_instruments(scenario, sim_options, estimate, data, &simulated);
    ++result.iterations;
    if (!result.simulation.ok()) {
      result.message = "the simulation of the instruments failed (" +
                       std::string(sim::to_string(result.simulation.status)) + ": " + result.simulation.message + ")";
      return result;
    }
    const ParallelFilterResult fz = parallel_filter(simulated, exact, options.parallel, kWhere);
    FLGRIP_DEMAND(fz.rows == filtered.rows);
    for (std::size_t k = 0; k < n; ++k)
      Z[k] = model::regressor(g, v, fz.fit.q[k], fz.fit.dq[k], fz.fit.ddq[k]);
    // Newton on sum (W Z G)^T W (tau - Phi pi(theta)) = 0, the instruments fixed.
    const Eigen::VectorXd before = theta;
    for (int step = 0; step < kNewtonSteps; ++step) {
      const Eigen::MatrixXd G = lumped_jacobian(estimate, unknowns);
      const model::LumpedVector pi = model::lumped_parameters(estimate);
      Eigen::MatrixXd H = Eigen::MatrixXd::Zero(p, p);
      Eigen::VectorXd b = Eigen::VectorXd::Zero(p);
      for (std::size_t k = 0; k < n; ++k) {
        const Eigen::MatrixXd A = w.asDiagonal() * (Z[k] * G);
        const Eigen::MatrixXd J = w.asDiagonal() * (Phi[k] * G);
        H.noalias() += A.transpose() * J;
        b.noalias() += A.transpose() * (w.asDiagonal() * (fit.tau[k] - Phi[k] * pi));
      }
      const Eigen::PartialPivLU<Eigen::MatrixXd> lu(H);
      const double rcond = lu.rcond();
      if (!(rcond > 1e-14)) {
        result.message = "the IV equations are singular (reciprocal condition number " + format_number(rcond) + ")";
        return result;
      }
      const Eigen::VectorXd delta = lu.solve(b);
      theta += delta;
      set_values(estimate, unknowns, theta);
      H_inv = lu.inverse();
      if ((delta.cwiseAbs().array() <= kNewtonTolerance * theta.cwiseAbs().array()).all()) break;
    }
    if (!theta.allFinite() || (theta.array() <= 0.0).head(4).any()) {
      result.message = "the IV estimate left the physical range";
      return result;
    }
    const double moved = ((theta - before).cwiseAbs().array() / scale.array()).maxCoeff();
    result.steps.push_back(moved);
    if (moved < iv_options.tolerance) {
      result.converged = true;
      break;
    }
  }

  // The IV sandwich from white angle noise (r^2 / 12) and the residuals' torque noise, with the
  // instruments of the last simulation.
  const double r = options.chain.encoder_resolution;
  const PropagatedCovariance c =
      propagated_covariance(filtered, estimate, unknowns, noise, Vec2::Constant(r * r / 12.0), &Z);
  result.torque_noise_std = c.torque_noise_std;
  Eigen::MatrixXd covariance = c.covariance;
  if (r > 0.0) {
    // The grid offset: a constant angle error delta_j; S = -H^-1 sum A_k^T W dr_k/d delta_j.
    const Eigen::MatrixXd G = lumped_jacobian(estimate, unknowns);
    const model::LumpedVector pi = model::lumped_parameters(estimate);
    Eigen::MatrixXd Atd = Eigen::MatrixXd::Zero(p, 2), H = Eigen::MatrixXd::Zero(p, p);
    for (std::size_t k = 0; k < n; ++k) {
      const Eigen::MatrixXd A = w.asDiagonal() * (Z[k] * G);
      H.noalias() += A.transpose() * (w.asDiagonal() * (Phi[k] * G));
      Atd.noalias() += A.transpose() * (w.asDiagonal() * torque_angle_jacobian(g, v, fit.q[k], fit.dq[k], fit.ddq[k], pi));
    }
    const Eigen::MatrixXd S = -H.partialPivLu().solve(Atd);
    result.encoder_offset_covariance = (r * r / 12.0) * S * S.transpose();
    covariance += result.encoder_offset_covariance;
  }

  NlsResult& iv = result.iv;
  iv.parameters = estimate;
  iv.num_residuals = static_cast<int>(2 * n);
  iv.rank = p;
  iv.iterations = result.iterations;
  iv.correlation = Eigen::MatrixXd::Identity(p, p);
  const std::vector<std::string> names = parameter_names(unknowns);
  for (int i = 0; i < p; ++i) iv.estimates.push_back({names[static_cast<std::size_t>(i)], theta[i], 0.0, 0.0, 0.0});
  replace_covariance(iv, covariance);
  iv.covariance_ok = covariance.allFinite();
  iv.converged = result.converged && iv.covariance_ok;
  iv.termination = result.converged ? "CONVERGENCE" : "NO_CONVERGENCE";
  result.ok = iv.converged;
  if (!result.converged)
    result.message = "no convergence: the last of " + std::to_string(result.iterations) + " simulations moved the estimate " +
                     format_number(result.steps.back()) + " std (tolerance " + format_number(iv_options.tolerance) + ")";
  else if (!iv.covariance_ok)
    result.message = "the IV covariance is not finite";
  return result;
}

EstimatorComparison compare_estimators(const NlsResult& a, const NlsResult& b) {
  FLGRIP_DEMAND(a.estimates.size() == b.estimates.size());
  const auto p = static_cast<Eigen::Index>(a.estimates.size());
  EstimatorComparison c;
  for (Eigen::VectorXd* x : {&c.a, &c.b, &c.std_a, &c.std_b, &c.difference, &c.z}) x->resize(p);
  for (Eigen::Index i = 0; i < p; ++i) {
    const ParameterEstimate &ea = a.estimates[static_cast<std::size_t>(i)], &eb = b.estimates[static_cast<std::size_t>(i)];
    FLGRIP_DEMAND(ea.name == eb.name);
    c.names.push_back(ea.name);
    c.a[i] = ea.value;
    c.b[i] = eb.value;
    c.std_a[i] = ea.std;
    c.std_b[i] = eb.std;
    c.difference[i] = eb.value - ea.value;
    c.z[i] = c.difference[i] / std::sqrt(ea.std * ea.std + eb.std * eb.std);
    const double az = std::abs(c.z[i]);
    if (!(az <= c.max_abs_z)) {  // NaN counts as worst
      c.max_abs_z = az;
      c.worst = ea.name;
    }
  }
  c.disagree = !(c.max_abs_z <= kEstimatorDisagreement);
  return c;
}

}  // namespace flgrip::ident

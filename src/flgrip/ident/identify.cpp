#include "flgrip/ident/identify.hpp"

#include <algorithm>
#include <optional>
#include <string>

#include <Eigen/Cholesky>

#include "flgrip/core/error.hpp"
#include "flgrip/model/dynamics.hpp"

namespace flgrip::ident {
namespace {

constexpr std::string_view kWhere = "identify";

/// Dataset shape rules (the CSV loader enforces them for files; in-memory data may break them).
void validate_dataset(const Dataset& d) {
  const double n = static_cast<double>(d.t.size());
  const std::string rule = "must equal data.t.size() = " + format_number(n);
  require(d.q.size() == d.t.size(), kWhere, "data.q.size()", static_cast<double>(d.q.size()), rule);
  require(d.tau.size() == d.t.size(), kWhere, "data.tau.size()", static_cast<double>(d.tau.size()),
          rule);
  require(d.dq.empty() || d.dq.size() == d.t.size(), kWhere, "data.dq.size()",
          static_cast<double>(d.dq.size()), "must be 0 (not measured) or data.t.size() = " +
                                                format_number(n));
  require(d.ddq.empty() || d.ddq.size() == d.t.size(), kWhere, "data.ddq.size()",
          static_cast<double>(d.ddq.size()), "must be 0 (not measured) or data.t.size() = " +
                                                 format_number(n));
}

bool is_valid_start(const model::Parameters& p, std::string* reason) {
  try {
    p.validate("linear estimate");
    return true;
  } catch (const InputError& e) {
    *reason = e.what();
    return false;
  }
}

/// The parallel filter's noise model: the per-joint rms residual of a linear fit weighted by
/// options.noise (floored at 1e-12 of the joint's rms torque, so that exact data stay weighted).
NoiseModel estimate_noise(const FitData& fit, const IdentificationOptions& options) {
  const LinearLsResult first = linear_least_squares(fit, options.known, options.unknowns, options.noise);
  const double g = options.known.g, v = options.known.coulomb_velocity;
  const model::LumpedVector pi = first.pi;
  Vec2 sum_r = Vec2::Zero(), sum_tau = Vec2::Zero();
  for (std::size_t k = 0; k < fit.size(); ++k) {
    const Vec2 r = fit.tau[k] - model::regressor(g, v, fit.q[k], fit.dq[k], fit.ddq[k]) * pi;
    sum_r += r.cwiseAbs2();
    sum_tau += fit.tau[k].cwiseAbs2();
  }
  const double n = static_cast<double>(fit.size());
  NoiseModel noise;
  for (int j = 0; j < 2; ++j) {
    const double floor = 1e-12 * std::sqrt(sum_tau[j] / n);
    noise.tau_std[j] = std::max({std::sqrt(sum_r[j] / n), floor, 1e-300});
  }
  return noise;
}

/// Sensitivity S (p x 2) of the fitted physical parameters to a constant error delta_j of joint j's
/// angle (an encoder's unknown grid offset) at the estimate: the Gauss-Newton step
/// S = -(A^T A)^-1 A^T dr/d delta, A = W Y G the weighted residuals' Jacobian (G = d pi / d theta),
/// dr/d delta_j = W (dY / dq_j) pi (torque_angle_jacobian).
Eigen::MatrixXd offset_sensitivity(const FitData& fit, const model::Parameters& estimate, const Unknowns& unknowns,
                                   const NoiseModel& noise) {
  const Eigen::MatrixXd G = lumped_jacobian(estimate, unknowns);
  const model::LumpedVector pi = model::lumped_parameters(estimate);
  const auto p = G.cols();
  const double g = estimate.g, v = estimate.coulomb_velocity;
  Eigen::MatrixXd AtA = Eigen::MatrixXd::Zero(p, p), Atd = Eigen::MatrixXd::Zero(p, 2);
  const Eigen::Vector2d w = noise.tau_std.cwiseInverse();
  for (std::size_t k = 0; k < fit.size(); ++k) {
    const model::RegressorMatrix Y = model::regressor(g, v, fit.q[k], fit.dq[k], fit.ddq[k]);
    const Eigen::MatrixXd A = w.asDiagonal() * (Y * G);
    AtA.noalias() += A.transpose() * A;
    Atd.noalias() += A.transpose() * (w.asDiagonal() * torque_angle_jacobian(g, v, fit.q[k], fit.dq[k], fit.ddq[k], pi));
  }
  return -AtA.ldlt().solve(Atd);
}

}  // namespace

void IdentificationOptions::validate(std::string_view where) const {
  const std::string w(where);
  noise.validate(where);
  filter.validate(w + ": filter");
  nls.validate(w + ": nls");
  parallel.validate(w + ": parallel");
  known.validate(w + ": known");
}

std::string_view to_string(IdentificationStatus status) {
  return enum_name(kIdentificationStatusNames, status, "unknown");
}

IdentificationResult identify(const Dataset& logged, const IdentificationOptions& options) {
  options.validate(kWhere);
  validate_dataset(logged);
  // Row j: the angle at t_j and the torque acting over [t_j, t_(j+1)) (ident/chain.hpp).
  const Dataset data = align_to_applied_torque(logged, options.chain);
  IdentificationResult result;
  const Unknowns& unknowns = options.unknowns;

  // 1. The samples to fit.
  FitData& fit = result.fit;
  NoiseModel noise = options.noise;
  std::optional<ParallelFilterResult> filtered;
  if (options.derivative_filter == DerivativeFilter::parallel) {
    filtered = parallel_filter(logged, options.chain, options.parallel, kWhere);  // aligns the held torque itself
    result.derivatives_estimated = true;
    result.filter_noise_gain = filtered->noise_gain;
    result.decimation = filtered->decimation;
    result.t = filtered->t;
    fit = filtered->fit;
    noise = estimate_noise(fit, options);
    result.estimated_noise = noise;
  } else if (data.has_velocities() && data.has_accelerations()) {
    result.t = data.t;
    fit = FitData{data.q, data.dq, data.ddq, data.tau};
  } else {
    // Zero-phase filter; only its centred interior is free of the end effects (differentiate.hpp).
    const DerivativeEstimate d = savitzky_golay(data.t, data.q, options.filter);
    result.derivatives_estimated = true;
    const double dt = (data.t.back() - data.t.front()) / static_cast<double>(data.size() - 1);
    result.filter_noise_gain = savitzky_golay_noise_gain(options.filter, dt);
    const auto b = static_cast<std::ptrdiff_t>(d.first), e = static_cast<std::ptrdiff_t>(d.last) + 1;
    const auto slice = [&](const auto& v) { return std::vector(v.begin() + b, v.begin() + e); };
    result.t = slice(data.t);
    fit.q = slice(d.q);
    fit.dq = data.has_velocities() ? slice(data.dq) : slice(d.dq);
    fit.ddq = data.has_accelerations() ? slice(data.ddq) : slice(d.ddq);
    fit.tau = slice(data.tau);
  }

  // 2. Linear least squares on the lumped parameters (throws InputError for invalid data).
  result.linear = linear_least_squares(fit, options.known, unknowns, noise);

  // 3. The Ceres start: the linear estimate when usable. Its friction comes straight from pi and
  // may be slightly negative on noisy data; Ceres bounds friction at 0, so start there instead.
  model::Parameters start = options.known;
  if (!options.start_from_linear) {
    result.start_note = "start_from_linear is off";
  } else if (result.linear.status != LinearStatus::ok) {
    result.start_note = "linear estimate unusable (" + std::string(to_string(result.linear.status)) +
                        ": " + result.linear.message + "); started from the known parameters";
  } else {
    model::Parameters candidate = result.linear.parameters;
    candidate.viscous = candidate.viscous.cwiseMax(0.0);
    candidate.coulomb = candidate.coulomb.cwiseMax(0.0);
    std::string reason;
    if (is_valid_start(candidate, &reason)) {
      start = candidate;
      result.started_from_linear = true;
    } else {
      result.start_note = reason + "; started from the known parameters";
    }
  }

  // 4. Nonlinear least squares on the physical parameters.
  result.nls = nonlinear_least_squares(fit, start, unknowns, noise, options.nls);
  // Parallel filter: the covariance propagated from white angle noise (the encoder's r^2 / 12)
  // and torque noise (its variance from the residuals) through the filter and the fit.
  if (filtered && result.nls.converged && result.nls.rank == unknowns.count()) {
    const double r = options.chain.encoder_resolution;
    const PropagatedCovariance c = propagated_covariance(*filtered, result.nls.parameters, unknowns, noise,
                                                         Vec2::Constant(r * r / 12.0));
    replace_covariance(result.nls, c.covariance);
    result.torque_noise_std = c.torque_noise_std;
  }
  // An encoder's count grid sits at an offset from the joint's zero that no rig knows, uniform in
  // one count: a constant angle error of variance r^2 / 12 per joint, common to every sample, which
  // no residual shows. Its share of the covariance: S diag(r^2 / 12) S^T.
  const double r = options.chain.encoder_resolution;
  if (r > 0.0 && result.nls.converged && result.nls.rank == unknowns.count()) {
    const Eigen::MatrixXd S = offset_sensitivity(fit, result.nls.parameters, unknowns, noise);
    result.encoder_offset_covariance = (r * r / 12.0) * S * S.transpose();
    replace_covariance(result.nls, result.nls.covariance + result.encoder_offset_covariance);
  }
  const NlsResult& nls = result.nls;
  const bool solver_converged = nls.termination.starts_with("CONVERGENCE") ||
                                nls.termination.starts_with("USER_SUCCESS");
  if (nls.converged) {
    result.status = IdentificationStatus::ok;
  } else if (solver_converged && !nls.covariance_ok) {
    result.status = IdentificationStatus::covariance_failed;
  } else {
    result.status = IdentificationStatus::no_convergence;
  }
  result.ok = result.status == IdentificationStatus::ok;
  if (!result.ok) result.message = std::string(to_string(result.status)) + ": " + nls.termination;

  // 5. Torques explained by the estimate, Y pi(theta_hat) (docs/model.md, "Regressor").
  const model::LumpedVector pi = model::lumped_parameters(nls.parameters);
  const double g = options.known.g, v = options.known.coulomb_velocity;
  result.tau_predicted.resize(fit.size());
  for (std::size_t k = 0; k < fit.size(); ++k) {
    result.tau_predicted[k] = model::regressor(g, v, fit.q[k], fit.dq[k], fit.ddq[k]) * pi;
  }
  return result;
}

}  // namespace flgrip::ident

#include "flgrip/tune/gradient.hpp"

#include <algorithm>
#include <cmath>

#include "flgrip/core/error.hpp"

namespace flgrip::tune {
namespace {

// The sampled constraints hold tau^2 <= (1 - kMargin) tau_max^2, so that a point on the limit is
// not declared infeasible by the re-check's integration error (about 1e-12 at rtol 1e-13).
constexpr double kMargin = 1e-12;

// The names of the variables: the tunable quantities the smooth evaluation differentiates (an
// InputError for a name that is not one).
std::vector<std::string> parameters_of(const std::vector<Variable>& variables) {
  std::vector<std::string> names;
  for (const Variable& v : variables) names.push_back(v.name);
  return names;
}

}  // namespace

double smooth_objective(const sim::SmoothResult& r, Objective objective, double effort_weight, double t_end) {
  double f = 0.0;
  for (int j = 0; j < 2; ++j) f += objective == Objective::ise ? r.ise[j] : std::sqrt(std::max(0.0, r.ise[j]) / t_end);
  return f + effort_weight * r.effort.sum();
}

SmoothTuning::SmoothTuning(const sim::Scenario& base, const sim::SimOptions& sim_options, const TuningOptions& options)
    : base_(base),
      options_(options),
      t_end_(sim_options.t_end),
      evaluator_(sim_options, parameters_of(options.variables), options.constraint_samples),
      samples_(static_cast<std::size_t>(options.constraint_samples) + 1) {
  FLGRIP_DEMAND(options.objective == Objective::ise || options.objective == Objective::rms_error);
  for (int j = 0; j < 2; ++j)
    if (std::isfinite(options.tau_max[j])) limits_.push_back({true, j, options.tau_max[j]});
  for (int j = 0; j < 2; ++j)
    if (std::isfinite(options.dq_max[j])) limits_.push_back({false, j, options.dq_max[j]});
  const std::size_t n = options.variables.size(), m = constraint_count();
  value_.gradient.assign(n, 0.0);
  value_.constraints.assign(m, 0.0);
  value_.jacobian.assign(m * n, 0.0);
}

const SmoothTuning::Value& SmoothTuning::evaluate(const std::vector<double>& x, bool gradient) {
  const sim::SmoothResult& r = evaluator_.run(apply(base_, options_.variables, x), gradient);
  ++runs_;
  if (gradient) ++gradient_runs_;
  Value& v = value_;
  v.status = r.status;
  const std::size_t n = options_.variables.size();
  if (!r.ok()) {
    // A failed integration is a bad point with no useful slope.
    v.objective = 1e6;
    std::fill(v.gradient.begin(), v.gradient.end(), 0.0);
    std::fill(v.constraints.begin(), v.constraints.end(), 1.0);
    std::fill(v.jacobian.begin(), v.jacobian.end(), 0.0);
    v.peak_torque = Vec2::Constant(kInf);
    v.peak_velocity = Vec2::Constant(kInf);
    return v;
  }
  v.objective = smooth_objective(r, options_.objective, options_.effort_weight, t_end_);
  v.effort = r.effort;
  if (gradient) {
    for (std::size_t k = 0; k < n; ++k) {
      double g = options_.effort_weight * r.d_effort[k].sum();
      for (int j = 0; j < 2; ++j)
        g += options_.objective == Objective::ise
                 ? r.d_ise[k][j]
                 : (r.ise[j] > 0.0 ? r.d_ise[k][j] / (2.0 * std::sqrt(r.ise[j] * t_end_)) : 0.0);
      v.gradient[k] = g;
    }
  }
  v.peak_torque.setZero();
  v.peak_velocity.setZero();
  for (std::size_t s = 0; s < samples_; ++s)
    for (int j = 0; j < 2; ++j) {
      v.peak_torque[j] = std::max(v.peak_torque[j], std::abs(r.tau[2 * s + j]));
      v.peak_velocity[j] = std::max(v.peak_velocity[j], std::abs(r.dq[2 * s + j]));
    }
  for (std::size_t l = 0; l < limits_.size(); ++l) {
    const Limit& lim = limits_[l];
    const std::vector<double>& y = lim.torque ? r.tau : r.dq;
    const std::vector<double>& dy = lim.torque ? r.d_tau : r.d_dq;
    const double inv2 = 1.0 / (lim.bound * lim.bound);
    for (std::size_t s = 0; s < samples_; ++s) {
      const std::size_t row = l * samples_ + s, at = 2 * s + static_cast<std::size_t>(lim.joint);
      v.constraints[row] = y[at] * y[at] * inv2 - (1.0 - kMargin);
      if (gradient)
        for (std::size_t k = 0; k < n; ++k)
          v.jacobian[row * n + k] = 2.0 * y[at] * dy[at * sim::kMaxParameters + k] * inv2;
    }
  }
  return v;
}

std::vector<double> SmoothTuning::pack() const {
  const Value& v = value_;
  std::vector<double> p = {static_cast<double>(static_cast<int>(v.status)), v.objective};
  p.insert(p.end(), v.gradient.begin(), v.gradient.end());
  p.insert(p.end(), v.constraints.begin(), v.constraints.end());
  p.insert(p.end(), v.jacobian.begin(), v.jacobian.end());
  for (const Vec2* w : {&v.peak_torque, &v.peak_velocity, &v.effort}) p.insert(p.end(), {(*w)[0], (*w)[1]});
  return p;
}

const SmoothTuning::Value& SmoothTuning::restore(const std::vector<double>& p, bool gradient) {
  Value& v = value_;
  FLGRIP_DEMAND(p.size() == 2 + v.gradient.size() + v.constraints.size() + v.jacobian.size() + 6);
  ++runs_;
  if (gradient) ++gradient_runs_;
  auto at = p.begin();
  v.status = static_cast<sim::Status>(static_cast<int>(*at++));
  v.objective = *at++;
  for (std::vector<double>* w : {&v.gradient, &v.constraints, &v.jacobian}) {
    std::copy(at, at + static_cast<std::ptrdiff_t>(w->size()), w->begin());
    at += static_cast<std::ptrdiff_t>(w->size());
  }
  for (Vec2* w : {&v.peak_torque, &v.peak_velocity, &v.effort}) {
    (*w)[0] = *at++;
    (*w)[1] = *at++;
  }
  return v;
}

}  // namespace flgrip::tune

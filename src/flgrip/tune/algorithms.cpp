#include "flgrip/tune/algorithms.hpp"

#include <algorithm>
#include <cmath>
#include <nlopt.hpp>

#include "flgrip/core/error.hpp"
#include "flgrip/core/nlopt_driver.hpp"

namespace flgrip::tune {

std::string_view to_string(Algorithm a) { return enum_name(kAlgorithmNames, a); }

Algorithm parse_algorithm(std::string_view text, std::string_view where) {
  if (const std::optional<Algorithm> a = find_enum(kAlgorithmNames, text)) return *a;
  throw InputError(std::string(where) + " = " + std::string(text) + ": must be one of " + enum_names_text(kAlgorithmNames));
}

bool is_gradient_based(Algorithm a) { return a == Algorithm::slsqp || a == Algorithm::mma; }
bool is_global(Algorithm a) { return a == Algorithm::mlsl || a == Algorithm::isres || a == Algorithm::direct; }

namespace {

nlopt::algorithm local_algorithm(Algorithm a) {
  switch (a) {
    case Algorithm::bobyqa: return nlopt::LN_BOBYQA;
    case Algorithm::slsqp: return nlopt::LD_SLSQP;
    case Algorithm::mma: return nlopt::LD_MMA;
    default: return nlopt::LN_COBYLA;
  }
}

// The objective and constraints NLopt sees (through the one NloptDriver). `penalty` > 0: the
// objective is f + penalty sum max(0, c)^2 and the constraints are not given to NLopt (for the
// bounds-only global searches). Non-finite values become 1e300.
struct Callbacks {
  const Problem* problem;
  double penalty = 0.0;
  std::vector<double> c, jac;  // scratch, sized once

  double objective(const double* u, double* grad) {
    const std::size_t n = problem->n;
    double f = problem->objective(u, grad);
    if (penalty > 0.0 && problem->m > 0) {
      const std::size_t m = problem->m;
      problem->constraints(u, c.data(), grad != nullptr ? jac.data() : nullptr);
      for (std::size_t i = 0; i < m; ++i) {
        const double v = std::max(0.0, c[i]);
        f += penalty * v * v;
        if (grad != nullptr && v > 0.0)
          for (std::size_t k = 0; k < n; ++k) grad[k] += 2.0 * penalty * v * jac[i * n + k];
      }
    }
    return std::isfinite(f) ? f : 1e300;
  }

  void constraints(const double* u, double* result, double* grad) const {
    problem->constraints(u, result, grad);
    for (std::size_t i = 0; i < problem->m; ++i)
      if (!std::isfinite(result[i])) result[i] = 1e300;
  }
};

std::string reason(nlopt::result r) {
  switch (r) {
    case nlopt::SUCCESS: return "success";
    case nlopt::STOPVAL_REACHED: return "stopval reached";
    case nlopt::FTOL_REACHED: return "ftol reached";
    case nlopt::XTOL_REACHED: return "xtol reached";
    case nlopt::MAXEVAL_REACHED: return "max evaluations reached";
    case nlopt::MAXTIME_REACHED: return "max time reached";
    default: return std::string("result ").append(std::to_string(static_cast<int>(r)));
  }
}

// One NLopt run from u, seeded; returns the stopping reason and updates u, value.
std::string run(NloptDriver& driver, nlopt::opt& opt, std::vector<double>& u, double& value, std::uint64_t seed) {
  const NloptOutcome outcome = driver.run(opt, u, value, seed);
  switch (outcome.stop) {
    case NloptOutcome::Stop::result: return reason(outcome.result);
    case NloptOutcome::Stop::roundoff_limited:
      return "roundoff limited (a normal stop: no further progress at this precision)";
    case NloptOutcome::Stop::callback_failed: return "forced stop (an evaluation failed: " + outcome.message + ")";
    case NloptOutcome::Stop::forced_stop: return "forced stop";
    case NloptOutcome::Stop::error: return "stopped: " + outcome.message;
  }
  return "?";
}

void common(nlopt::opt& opt, std::size_t n) {
  opt.set_lower_bounds(std::vector<double>(n, 0.0));
  opt.set_upper_bounds(std::vector<double>(n, 1.0));
}

}  // namespace

std::string nlopt_name(Algorithm a) {
  switch (a) {
    case Algorithm::bobyqa: return "LN_BOBYQA";
    case Algorithm::slsqp: return "LD_SLSQP";
    case Algorithm::mma: return "LD_MMA";
    case Algorithm::mlsl: return "G_MLSL_LDS";
    case Algorithm::isres: return "GN_ISRES";
    case Algorithm::direct: return "GN_DIRECT_L";
    case Algorithm::cobyla: return "LN_COBYLA";
  }
  return "?";
}

OptimizerOutcome minimize(const Problem& p, const OptimizerOptions& o) {
  FLGRIP_DEMAND(p.n >= 1 && p.start.size() == p.n);
  FLGRIP_DEMAND(!(o.algorithm == Algorithm::bobyqa && p.m > 0));
  OptimizerOutcome out;
  out.u = p.start;
  for (double& v : out.u) v = std::clamp(v, 0.0, 1.0);
  const unsigned n = static_cast<unsigned>(p.n);
  Callbacks cb{&p, 0.0, std::vector<double>(p.m), std::vector<double>(p.m * p.n)};
  NloptDriver driver([&cb](const double* u, double* grad) { return cb.objective(u, grad); },
                     [&cb](const double* u, double* c, double* jac) { cb.constraints(u, c, jac); });

  const auto local = [&](Algorithm a, std::vector<double>& u) {
    FLGRIP_DEMAND(!(a == Algorithm::bobyqa && p.m > 0));
    nlopt::opt opt(local_algorithm(a), n);
    common(opt, p.n);
    cb.penalty = 0.0;
    driver.set_min_objective(opt);
    if (p.m > 0) driver.add_inequality_constraints(opt, std::vector<double>(p.m, o.constraint_tol));
    opt.set_xtol_rel(o.xtol_rel);
    // With exact gradients a flat objective near the optimum is no reason to stop: xtol decides.
    opt.set_ftol_rel(is_gradient_based(a) ? 0.0 : o.ftol_rel);
    opt.set_maxeval(o.max_evaluations);
    return run(driver, opt, u, out.value, o.seed);
  };

  if (!is_global(o.algorithm)) {
    out.algorithm = nlopt_name(o.algorithm);
    out.stopping_reason = local(o.algorithm, out.u);
    return out;
  }

  // Global search, then a local refinement with the true constraints from its best point.
  nlopt::algorithm global = o.algorithm == Algorithm::isres ? nlopt::GN_ISRES
                            : o.algorithm == Algorithm::direct ? nlopt::GN_DIRECT_L
                                                               : nlopt::G_MLSL_LDS;
  nlopt::opt opt(global, n);
  common(opt, p.n);
  if (o.algorithm == Algorithm::isres && p.m > 0) {
    driver.add_inequality_constraints(opt, std::vector<double>(p.m, o.constraint_tol));
  } else if (p.m > 0) {
    // MLSL and DIRECT-L take bounds only: a quadratic penalty on the (relative) constraint values,
    // weighted by 1e3 times the objective's scale at the start.
    cb.penalty = 0.0;
    const double f0 = std::abs(p.objective(out.u.data(), nullptr));
    cb.penalty = 1e3 * std::max(f0, 1e-300);
  }
  driver.set_min_objective(opt);
  opt.set_maxeval(o.global_evaluations);
  nlopt::opt sub(local_algorithm(o.local), n);  // MLSL's local searches (unconstrained: penalty)
  if (o.algorithm == Algorithm::mlsl) {
    common(sub, p.n);
    sub.set_xtol_rel(1e-6);
    sub.set_ftol_rel(1e-10);
    sub.set_maxeval(std::max(20, o.max_evaluations / 4));
    opt.set_local_optimizer(sub);
  }
  opt.set_xtol_rel(o.algorithm == Algorithm::isres ? 0.0 : 1e-6);
  out.global_stopping_reason = run(driver, opt, out.u, out.value, o.seed);
  out.algorithm = nlopt_name(o.algorithm);
  if (o.algorithm == Algorithm::mlsl) out.algorithm.append("(").append(nlopt_name(o.local)).append(")");
  out.algorithm.append(" + ").append(nlopt_name(o.local));
  out.stopping_reason = local(o.local, out.u);
  return out;
}

}  // namespace flgrip::tune

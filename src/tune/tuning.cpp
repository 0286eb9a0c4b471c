#include "tune/tuning.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <array>
#include <nlopt.hpp>

#include "core/error.hpp"
#include "sim/simulate.hpp"

namespace flgrip::tune {

std::string_view to_string(Objective objective) {
  switch (objective) {
    case Objective::rms_error: return "rms_error";
    case Objective::max_error: return "max_error";
    case Objective::final_error: return "final_error";
  }
  return "?";
}

Objective parse_objective(std::string_view text, std::string_view where) {
  if (text == "rms_error") return Objective::rms_error;
  if (text == "max_error") return Objective::max_error;
  if (text == "final_error") return Objective::final_error;
  throw InputError(std::string(where) + ": objective = " + std::string(text) +
                   ": must be one of rms_error, max_error, final_error");
}

void TuningOptions::validate(std::string_view where, const sim::Scenario& base) const {
  require(!variables.empty(), where, "variables", 0, "must name at least one decision variable");
  for (const Variable& v : variables) {
    const bool known = v.name == "omega0_1" || v.name == "omega0_2" || v.name == "zeta1" || v.name == "zeta2" || v.name == "ta";
    if (!known)
      throw InputError(std::string(where) + ": variable " + v.name + ": must be one of omega0_1, omega0_2, zeta1, zeta2, ta");
    require(std::isfinite(v.lower) && std::isfinite(v.upper) && v.lower < v.upper && v.lower > 0.0, where,
            v.name + "_lower", v.lower, "bounds must be finite with 0 < lower < upper");
    require(v.start >= v.lower && v.start <= v.upper, where, v.name + "_start", v.start, "must lie within the bounds");
    if (v.name == "ta")
      require(v.upper <= 0.5 * base.reference.Tf(), where, "ta_upper", v.upper,
              "must be <= tf / 2 = " + format_number(0.5 * base.reference.Tf()) + " s");
  }
  for (int j = 0; j < 2; ++j)
    require(!std::isnan(tau_max[j]) && tau_max[j] > 0.0, where, "tau_max" + std::to_string(j + 1), tau_max[j],
            "must be > 0 N m (inf = none)");
  require(max_evaluations >= 1, where, "max_evaluations", max_evaluations, "must be >= 1");
}

sim::Scenario apply(const sim::Scenario& base, const std::vector<Variable>& variables, const std::vector<double>& x) {
  sim::Scenario sc = base;
  // The current gains expressed as omega0 = sqrt(Kp), zeta = Kd / (2 omega0), then overridden.
  Vec2 omega0 = sc.controller.gains.kp.cwiseSqrt(), zeta;
  for (int j = 0; j < 2; ++j) zeta[j] = omega0[j] > 0.0 ? sc.controller.gains.kd[j] / (2.0 * omega0[j]) : 0.0;
  double ta = base.reference.is_trapezoid() ? base.reference.Ta() : 0.0;
  for (std::size_t i = 0; i < variables.size(); ++i) {
    const std::string& n = variables[i].name;
    if (n == "omega0_1") omega0[0] = x[i];
    else if (n == "omega0_2") omega0[1] = x[i];
    else if (n == "zeta1") zeta[0] = x[i];
    else if (n == "zeta2") zeta[1] = x[i];
    else if (n == "ta") ta = x[i];
  }
  const Vec2 ki = sc.controller.gains.ki;
  sc.controller.gains = control::Gains::from_damping(zeta, omega0);
  sc.controller.gains.ki = ki;
  if (base.reference.is_trapezoid()) {
    const trajectory::TrapezoidTrajectory& tr = base.reference.trapezoid();
    const Vec2 q0(tr.joint(0).q_start(), tr.joint(1).q_start()), qf(tr.joint(0).q_goal(), tr.joint(1).q_goal());
    sc.reference = trajectory::TrapezoidTrajectory::from_times(q0, qf, tr.Tf(), std::min(ta, 0.5 * tr.Tf()));
  }
  return sc;
}

namespace {

double objective_of(const sim::Metrics& m, Objective o) {
  switch (o) {
    case Objective::rms_error: return m.rms_error.sum();
    case Objective::max_error: return m.max_abs_error.sum();
    case Objective::final_error: return m.final_error.sum();
  }
  return kInf;
}

struct Context {
  const sim::Scenario* base;
  const TuningOptions* options;
  sim::Simulator* simulator;
  std::vector<Evaluation>* history;
  const RobustTuning* robust = nullptr;  // set: evaluate over the ensemble
  // The last evaluation's point and result, shared by the objective and constraint callbacks.
  std::vector<double> last_x;
  Evaluation last;
};

std::vector<double> unscale(const std::vector<Variable>& v, const double* u) {
  std::vector<double> x(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) x[i] = v[i].lower + std::clamp(u[i], 0.0, 1.0) * (v[i].upper - v[i].lower);
  return x;
}

const Evaluation& evaluate(Context& c, const double* u) {
  std::vector<double> x = unscale(c.options->variables, u);
  if (x == c.last_x && !c.history->empty()) return c.last;
  Evaluation e;
  e.x = x;
  if (c.robust == nullptr) {
    const sim::SimSummary s = c.simulator->run(apply(*c.base, c.options->variables, x));
    e.status = s.status;
    e.peak_torque = s.metrics.peak_abs_torque;
    e.objective = s.ok() ? objective_of(s.metrics, c.options->objective) : 1e6;  // a failed run is a bad point
  } else {
    // The same draws for every candidate (common random numbers): the design's seed is fixed.
    robust::CampaignOptions co;
    co.samples = c.robust->samples;
    co.seed = c.robust->seed;
    co.design = robust::DesignKind::latin_hypercube;
    co.threads = c.robust->threads;
    const robust::Campaign campaign =
        robust::run_campaign(apply(*c.base, c.options->variables, x), c.simulator->options(), c.robust->uncertain, co);
    std::vector<double> objective, peak1, peak2;
    for (const robust::SampleResult& r : campaign.samples) {
      // A failed sample counts as a bad one (it stays in the quantiles).
      objective.push_back(r.status == sim::Status::success ? objective_of(r.metrics, c.options->objective) : 1e6);
      peak1.push_back(r.status == sim::Status::success ? r.metrics.peak_abs_torque[0] : 1e6);
      peak2.push_back(r.status == sim::Status::success ? r.metrics.peak_abs_torque[1] : 1e6);
    }
    const auto quantile = [](std::vector<double> v, double p) {
      std::sort(v.begin(), v.end());
      const std::size_t k = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(v.size() * p - 1e-9)));
      return v[std::min(k, v.size()) - 1];
    };
    e.objective = quantile(objective, c.robust->quantile);
    e.peak_torque = Vec2(quantile(peak1, 1.0 - c.robust->alpha), quantile(peak2, 1.0 - c.robust->alpha));
    e.status = campaign.failures == 0 ? sim::Status::success : sim::Status::integrator_failure;
  }
  c.history->push_back(e);
  c.last_x = x;
  c.last = e;
  return c.last;
}

// NLopt callbacks: never let an exception cross them (error tier 4).
double objective_callback(unsigned n, const double* u, double* grad, void* data) {
  (void)n;
  (void)grad;  // derivative-free
  try {
    return evaluate(*static_cast<Context*>(data), u).objective;
  } catch (...) {
    return 1e6;
  }
}

void torque_callback(unsigned m, double* result, unsigned n, const double* u, double* grad, void* data) {
  (void)n;
  (void)grad;
  Context& c = *static_cast<Context*>(data);
  try {
    const Evaluation& e = evaluate(c, u);
    for (unsigned j = 0; j < m; ++j)
      result[j] = std::isfinite(c.options->tau_max[j]) ? e.peak_torque[j] / c.options->tau_max[j] - 1.0 : -1.0;
  } catch (...) {
    for (unsigned j = 0; j < m; ++j) result[j] = 1.0;
  }
}

}  // namespace

namespace {
TuningResult optimize(const sim::Scenario& base, const sim::SimOptions& sim_options, const TuningOptions& options,
                      const RobustTuning* robust) {
  options.validate("tuning", base);
  const auto start_time = std::chrono::steady_clock::now();
  TuningResult r;
  sim::Simulator simulator(sim_options);
  Context context{&base, &options, &simulator, &r.history, robust, {}, {}};
  const std::size_t n = options.variables.size();
  nlopt::opt opt(nlopt::LN_COBYLA, static_cast<unsigned>(n));
  opt.set_lower_bounds(std::vector<double>(n, 0.0));
  opt.set_upper_bounds(std::vector<double>(n, 1.0));
  opt.set_min_objective(objective_callback, &context);
  opt.add_inequality_mconstraint(torque_callback, &context, std::vector<double>(2, 1e-9));
  opt.set_xtol_rel(options.xtol_rel);
  opt.set_ftol_rel(1e-12);
  opt.set_maxeval(options.max_evaluations);
  std::vector<double> u(n);
  for (std::size_t i = 0; i < n; ++i)
    u[i] = (options.variables[i].start - options.variables[i].lower) / (options.variables[i].upper - options.variables[i].lower);
  double value = 0.0;
  r.algorithm = "LN_COBYLA";
  try {
    const nlopt::result result = opt.optimize(u, value);
    r.stopping_reason = result == nlopt::XTOL_REACHED   ? "xtol reached"
                        : result == nlopt::FTOL_REACHED ? "ftol reached"
                        : result == nlopt::MAXEVAL_REACHED ? "max evaluations reached"
                                                           : "success (" + std::to_string(static_cast<int>(result)) + ")";
  } catch (const nlopt::roundoff_limited&) {
    r.stopping_reason = "roundoff limited (the point is usually converged)";
  } catch (const std::exception& e) {
    r.stopping_reason = std::string("stopped: ") + e.what();
  }
  // COBYLA may end at an infeasible point: return the best feasible evaluation instead.
  const Evaluation* best = nullptr;
  for (const Evaluation& e : r.history) {
    bool feasible = e.status == sim::Status::success;
    for (int j = 0; j < 2; ++j) feasible = feasible && (!std::isfinite(options.tau_max[j]) || e.peak_torque[j] <= options.tau_max[j]);
    if (feasible && (best == nullptr || e.objective < best->objective)) best = &e;
  }
  r.x = best != nullptr ? best->x : unscale(options.variables, u.data());
  r.evaluations = static_cast<int>(r.history.size());
  // The independent re-check: a fresh simulator at the returned point (robust: the ensemble again).
  r.recheck = sim::simulate(apply(base, options.variables, r.x), sim_options);
  Vec2 peak = r.recheck.metrics.peak_abs_torque;
  if (robust == nullptr) {
    r.objective = r.recheck.ok() ? objective_of(r.recheck.metrics, options.objective) : kInf;
  } else {
    Context again{&base, &options, &simulator, nullptr, robust, {}, {}};
    std::vector<Evaluation> scratch;
    again.history = &scratch;
    std::vector<double> u_x(n);  // r.x in the unit cube
    for (std::size_t i = 0; i < n; ++i)
      u_x[i] = (r.x[i] - options.variables[i].lower) / (options.variables[i].upper - options.variables[i].lower);
    const Evaluation& e = evaluate(again, u_x.data());
    r.objective = e.objective;
    peak = e.peak_torque;
  }
  r.max_violation = 0.0;
  for (int j = 0; j < 2; ++j) {
    if (!std::isfinite(options.tau_max[j])) continue;
    const double ratio = peak[j] / options.tau_max[j];
    r.max_violation = std::max(r.max_violation, ratio - 1.0);
    if (ratio > 1.0 - 1e-2) r.active.push_back("tau_max" + std::to_string(j + 1) + " (within 1 % of its limit)");
  }
  r.feasible = r.recheck.ok() && r.max_violation <= 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const Variable& v = options.variables[i];
    const double tol = 1e-6 * (v.upper - v.lower);
    if (r.x[i] <= v.lower + tol) r.active.push_back(v.name + " at its lower bound");
    if (r.x[i] >= v.upper - tol) r.active.push_back(v.name + " at its upper bound");
  }
  r.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_time).count();
  return r;
}
}  // namespace

TuningResult tune(const sim::Scenario& base, const sim::SimOptions& sim_options, const TuningOptions& options) {
  return optimize(base, sim_options, options, nullptr);
}

TuningResult tune_robust(const sim::Scenario& base, const sim::SimOptions& sim_options, const TuningOptions& options,
                         const RobustTuning& robust) {
  require(robust.samples >= 8, "tuning", "ensemble_samples", static_cast<double>(robust.samples), "must be >= 8");
  require(robust.quantile > 0.0 && robust.quantile < 1.0, "tuning", "quantile", robust.quantile, "must be in (0, 1)");
  require(robust.alpha > 0.0 && robust.alpha < 1.0, "tuning", "alpha", robust.alpha, "must be in (0, 1)");
  return optimize(base, sim_options, options, &robust);
}

RobustVerification verify_robust(const sim::Scenario& base, const sim::SimOptions& sim_options,
                                 const TuningOptions& options, const RobustTuning& robust, const std::vector<double>& x) {
  robust::CampaignOptions co;
  co.samples = robust.verification_samples;
  co.seed = robust.seed + 1;  // a fresh ensemble, independent of the one tuned on
  co.design = robust::DesignKind::monte_carlo;
  co.threads = robust.threads;
  const robust::Campaign c = robust::run_campaign(apply(base, options.variables, x), sim_options, robust.uncertain, co);
  RobustVerification v;
  v.samples = c.samples.size();
  v.failures = c.failures;
  std::vector<double> objective, peaks[2];
  for (const robust::SampleResult& r : c.samples) {
    if (r.status != sim::Status::success) continue;
    objective.push_back(objective_of(r.metrics, options.objective));
    for (int j = 0; j < 2; ++j) peaks[j].push_back(r.metrics.peak_abs_torque[j]);
  }
  const robust::SummaryStatistics s = robust::summarize(objective);
  v.objective_quantile = robust.quantile == 0.95 ? s.p95 : robust.quantile == 0.99 ? s.p99 : s.p50;
  v.objective_quantile_ci95 = robust.quantile == 0.95 ? s.p95_ci95 : robust.quantile == 0.99 ? s.p99_ci95 : s.p50_ci95;
  for (int j = 0; j < 2; ++j) v.torque_exceedance[j] = robust::exceedance(peaks[j], options.tau_max[j]);
  return v;
}

}  // namespace flgrip::tune

#include "flgrip/tune/tuning.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <array>
#include <memory>

#include "flgrip/core/error.hpp"
#include "flgrip/core/statistics.hpp"
#include "flgrip/robust/metrics.hpp"
#include "flgrip/sim/quantities.hpp"
#include "flgrip/sim/sensitivity.hpp"
#include "flgrip/sim/simulate.hpp"
#include "flgrip/tune/gradient.hpp"

namespace flgrip::tune {

std::string_view to_string(Objective objective) { return enum_name(kObjectiveNames, objective); }

Objective parse_objective(std::string_view text, std::string_view where) {
  return parse_enum(kObjectiveNames, text, where, "objective");
}

namespace {
void validate_algorithm(const TuningOptions& o, std::string_view where, const sim::Scenario& base) {
  const std::string w(where);
  const bool overshoot = std::isfinite(o.overshoot_max[0]) || std::isfinite(o.overshoot_max[1]);
  const bool limited = std::isfinite(o.tau_max[0]) || std::isfinite(o.tau_max[1]) || std::isfinite(o.dq_max[0]) ||
                       std::isfinite(o.dq_max[1]) || overshoot;
  const auto bobyqa_check = [&](Algorithm a, const char* key) {
    if (a == Algorithm::bobyqa && limited)
      throw InputError(w + "." + key + " = bobyqa: handles bound constraints only, but tau_max1/2 or dq_max1/2 " +
                       "set limits; use cobyla, slsqp, mma, isres, mlsl or direct, or drop the limits");
  };
  bobyqa_check(o.algorithm, "algorithm");
  if (o.local) {
    if (is_global(*o.local))
      throw InputError(w + ".local_algorithm = " + std::string(to_string(*o.local)) +
                       ": must be a local algorithm (cobyla, bobyqa, slsqp, mma)");
    bobyqa_check(*o.local, "local_algorithm");
  }
  require(o.global_evaluations >= 1, where, "global_evaluations", o.global_evaluations, "must be >= 1");
  require(o.constraint_samples >= 1 && o.constraint_samples <= 100000, where, "constraint_samples", o.constraint_samples,
          "must be in [1, 100000]");
  require(std::isfinite(o.effort_weight) && o.effort_weight >= 0.0, where, "effort_weight", o.effort_weight,
          "must be a finite number >= 0");
  if (!o.uses_smooth_evaluator(base)) return;
  if (overshoot)
    throw InputError(w + ".overshoot_max1/2: the overshoot after Tf is a maximum, not differentiable; use a "
                         "derivative-free algorithm (cobyla, or a global search with local_algorithm = cobyla) and no "
                         "effort_weight");
  // Gradients (or the effort integral) come from the smooth CVODES evaluation.
  std::string what = w;
  if (o.effort_weight > 0.0 && !is_gradient_based(o.local_algorithm(base)))
    what.append(".effort_weight = ").append(format_number(o.effort_weight));
  else
    what.append(".algorithm = ").append(to_string(o.algorithm));
  if (o.objective != Objective::ise && o.objective != Objective::rms_error)
    throw InputError(what + ": needs a smooth objective (ise or rms_error), not objective = " +
                     std::string(to_string(o.objective)));
  sim::require_smooth(base, what);
  if (o.variables.size() > static_cast<std::size_t>(sim::kDualDirections))
    throw InputError(what + ": differentiates at most " + std::to_string(sim::kDualDirections) +
                     " variables at once (one dual direction each), not " + std::to_string(o.variables.size()) +
                     ": tune fewer, or use a derivative-free algorithm (cobyla)");
}
}  // namespace

void TuningOptions::validate(std::string_view where, const sim::Scenario& base) const {
  require(!variables.empty(), where, "variables", 0, "must name at least one decision variable");
  for (const Variable& v : variables) {
    const sim::Quantity* q = sim::find_quantity(v.name);
    if (q == nullptr || !q->is(sim::kTunable))
      throw InputError(std::string(where) + ": variable " + v.name + ": must be one of " +
                       sim::quantity_names_text(sim::kTunable));
    require(std::isfinite(v.lower) && std::isfinite(v.upper) && v.lower < v.upper && v.lower > 0.0, where,
            v.name + "_lower", v.lower, "bounds must be finite with 0 < lower < upper");
    require(v.start >= v.lower && v.start <= v.upper, where, v.name + "_start", v.start, "must lie within the bounds");
    if (v.name == "ta")
      require(v.upper <= 0.5 * base.reference.Tf(), where, "ta_upper", v.upper,
              "must be <= tf / 2 = " + format_number(0.5 * base.reference.Tf()) + " s");
  }
  for (int j = 0; j < 2; ++j) {
    require(!std::isnan(tau_max[j]) && tau_max[j] > 0.0, where, "tau_max" + std::to_string(j + 1), tau_max[j],
            "must be > 0 N m (inf = none)");
    require(!std::isnan(dq_max[j]) && dq_max[j] > 0.0, where, std::string("dq_max").append(std::to_string(j + 1)), dq_max[j],
            "must be > 0 rad/s (inf = none)");
    require(!std::isnan(overshoot_max[j]) && overshoot_max[j] > 0.0, where,
            std::string("overshoot_max").append(std::to_string(j + 1)), overshoot_max[j], "must be > 0 rad (inf = none)");
  }
  require(max_evaluations >= 1, where, "max_evaluations", max_evaluations, "must be >= 1");
  validate_algorithm(*this, where, base);
}

bool TuningOptions::uses_smooth_evaluator(const sim::Scenario& base) const {
  return is_gradient_based(algorithm) || (is_global(algorithm) && is_gradient_based(local_algorithm(base))) ||
         effort_weight > 0.0;
}

Algorithm TuningOptions::local_algorithm(const sim::Scenario& base) const {
  if (!is_global(algorithm)) return algorithm;
  if (local) return *local;
  // auto: gradients where the objective and the study are smooth.
  if (objective != Objective::ise && objective != Objective::rms_error) return Algorithm::cobyla;
  try {
    sim::require_smooth(base, "");
  } catch (const InputError&) {
    return Algorithm::cobyla;
  }
  return Algorithm::slsqp;
}

sim::Scenario apply(const sim::Scenario& base, const std::vector<Variable>& variables, const std::vector<double>& x) {
  // The current gains expressed as omega0 = sqrt(Kp), zeta = Kd / (2 omega0), then overridden.
  sim::TuningPoint point = sim::tuning_point(base);
  for (std::size_t i = 0; i < variables.size(); ++i) {
    const sim::Quantity* q = sim::find_quantity(variables[i].name);
    FLGRIP_DEMAND(q != nullptr && q->coordinate != nullptr);  // TuningOptions::validate checked the names
    q->coordinate(point) = x[i];
  }
  return sim::with_tuning_point(base, point);
}

double objective_value(Objective objective, const sim::Metrics& m) {
  switch (objective) {
    case Objective::rms_error: return m.rms_error.sum();
    case Objective::max_error: return m.max_abs_error.sum();
    case Objective::final_error: return m.final_error.sum();
    case Objective::ise: return m.ise.sum();
  }
  return kInf;
}

namespace {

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

// An Evaluation as the numbers a journal keeps (x aside), and back.
std::vector<double> pack(const Evaluation& e) {
  return {e.objective,     e.peak_torque[0], e.peak_torque[1], e.peak_velocity[0],
          e.peak_velocity[1], e.overshoot[0], e.overshoot[1],  static_cast<double>(static_cast<int>(e.status))};
}
bool unpack(const std::vector<double>& v, Evaluation& e) {
  if (v.size() != 8) return false;
  e.objective = v[0];
  e.peak_torque = Vec2(v[1], v[2]);
  e.peak_velocity = Vec2(v[3], v[4]);
  e.overshoot = Vec2(v[5], v[6]);
  e.status = static_cast<sim::Status>(static_cast<int>(v[7]));
  return true;
}

const Evaluation& evaluate(Context& c, const double* u) {
  std::vector<double> x = unscale(c.options->variables, u);
  if (x == c.last_x && !c.history->empty()) return c.last;
  Evaluation e;
  e.x = x;
  EvaluationJournal* journal = c.options->journal;
  const EvaluationJournal::Kind kind = c.robust == nullptr ? EvaluationJournal::simulation : EvaluationJournal::ensemble;
  const std::vector<double>* saved = journal != nullptr ? journal->replay(kind, x) : nullptr;
  const bool replayed = saved != nullptr && unpack(*saved, e);
  if (replayed) {
    // Replayed from the checkpoint: exactly what the live evaluation returned.
  } else if (c.robust == nullptr) {
    const sim::SimSummary s = c.simulator->run(apply(*c.base, c.options->variables, x));
    e.status = s.status;
    e.peak_torque = s.metrics.peak_abs_torque;
    e.peak_velocity = s.metrics.peak_abs_velocity;
    e.overshoot = s.metrics.max_abs_error_phase[static_cast<int>(trajectory::Phase::hold)];
    e.objective = s.ok() ? objective_value(c.options->objective, s.metrics) : 1e6;  // a failed run is a bad point
  } else {
    // The same draws for every candidate (common random numbers): the design's seed is fixed.
    robust::CampaignOptions co;
    co.samples = c.robust->samples;
    co.seed = c.robust->seed;
    co.design = robust::DesignKind::latin_hypercube;
    co.threads = c.robust->threads;
    const robust::Campaign campaign =
        robust::run_campaign(apply(*c.base, c.options->variables, x), c.simulator->options(), c.robust->uncertain, co,
                             nullptr, c.robust->correlated ? &*c.robust->correlated : nullptr);
    std::vector<double> objective, peak1, peak2;
    for (const robust::SampleResult& r : campaign.samples) {
      // A failed sample counts as a bad one (it stays in the quantiles).
      objective.push_back(r.status == sim::Status::success ? objective_value(c.options->objective, r.metrics) : 1e6);
      peak1.push_back(r.status == sim::Status::success ? r.metrics.peak_abs_torque[0] : 1e6);
      peak2.push_back(r.status == sim::Status::success ? r.metrics.peak_abs_torque[1] : 1e6);
    }
    e.objective = empirical_quantile(objective, c.robust->quantile);
    e.peak_torque = Vec2(empirical_quantile(peak1, 1.0 - c.robust->alpha), empirical_quantile(peak2, 1.0 - c.robust->alpha));
    e.status = campaign.failures == 0 ? sim::Status::success : sim::Status::integrator_failure;
  }
  if (journal != nullptr && !replayed) journal->record(kind, x, pack(e));
  c.history->push_back(e);
  if (c.options->progress != nullptr) c.options->progress(c.history->size(), c.options->max_evaluations);
  c.last_x = x;
  c.last = e;
  return c.last;
}

// The simulation evaluation as NLopt sees it: never let an exception cross a callback (error tier 4).
double simulated_objective(Context& c, const double* u) {
  try {
    return evaluate(c, u).objective;
  } catch (...) {
    return 1e6;
  }
}

// limited: joint j for a torque limit, 2 + j for a velocity limit, 4 + j for an overshoot limit.
void simulated_constraints(Context& c, const std::vector<int>& limited, const double* u, double* result) {
  try {
    const Evaluation& e = evaluate(c, u);
    for (std::size_t i = 0; i < limited.size(); ++i) {
      const int j = limited[i] % 2;
      result[i] = limited[i] < 2   ? e.peak_torque[j] / c.options->tau_max[j] - 1.0
                  : limited[i] < 4 ? e.peak_velocity[j] / c.options->dq_max[j] - 1.0
                                   : e.overshoot[j] / c.options->overshoot_max[j] - 1.0;
    }
  } catch (...) {
    for (std::size_t i = 0; i < limited.size(); ++i) result[i] = 1.0;
  }
}

// The smooth evaluation (CVODES with sensitivities) at the last point, shared by the objective and
// constraint callbacks; a point is re-run only when it is new or now needs the gradient.
struct SmoothContext {
  SmoothTuning* smooth;
  const TuningOptions* options;
  std::vector<Evaluation>* history;
  std::vector<double> last_x;
  bool last_gradient = false;
  const SmoothTuning::Value* value = nullptr;
};

const SmoothTuning::Value& smooth_evaluate(SmoothContext& c, const double* u, bool gradient) {
  std::vector<double> x = unscale(c.options->variables, u);
  if (c.value != nullptr && x == c.last_x && (c.last_gradient || !gradient)) return *c.value;
  const bool new_point = c.value == nullptr || x != c.last_x;
  EvaluationJournal* journal = c.options->journal;
  if (journal == nullptr) {
    c.value = &c.smooth->evaluate(x, gradient);
  } else {
    const EvaluationJournal::Kind kind = gradient ? EvaluationJournal::smooth_gradient : EvaluationJournal::smooth;
    const std::vector<double>* saved = journal->replay(kind, x);
    if (saved != nullptr && saved->size() == c.smooth->pack().size()) {
      c.value = &c.smooth->restore(*saved, gradient);
    } else {
      c.value = &c.smooth->evaluate(x, gradient);
      journal->record(kind, x, c.smooth->pack());
    }
  }
  c.last_gradient = gradient;
  if (new_point) {
    Evaluation e;
    e.x = x;
    e.objective = c.value->objective;
    e.peak_torque = c.value->peak_torque;
    e.peak_velocity = c.value->peak_velocity;
    e.status = c.value->status;
    c.history->push_back(e);
    if (c.options->progress != nullptr) c.options->progress(c.history->size(), c.options->max_evaluations);
  }
  c.last_x = std::move(x);
  return *c.value;
}

}  // namespace

namespace {
TuningResult optimize(const sim::Scenario& base, const sim::SimOptions& sim_options, const TuningOptions& options,
                      const RobustTuning* robust) {
  options.validate("tuning", base);
  if (robust != nullptr && options.uses_smooth_evaluator(base))
    throw InputError("tuning: robust = true: robust tuning is derivative-free (algorithm = cobyla, bobyqa, isres, direct "
                     "or mlsl with local_algorithm = cobyla; no effort_weight)");
  if (robust != nullptr && (std::isfinite(options.dq_max[0]) || std::isfinite(options.dq_max[1]) ||
                            std::isfinite(options.overshoot_max[0]) || std::isfinite(options.overshoot_max[1])))
    throw InputError("tuning: robust = true: dq_max1/2 and overshoot_max1/2 are not supported in robust tuning yet");
  const auto start_time = std::chrono::steady_clock::now();
  TuningResult r;
  sim::Simulator simulator(sim_options);
  Context context{&base, &options, &simulator, &r.history, robust, {}, {}};
  const std::size_t n = options.variables.size();
  std::vector<double> range(n);
  for (std::size_t i = 0; i < n; ++i) range[i] = options.variables[i].upper - options.variables[i].lower;

  Problem problem;
  problem.n = n;
  problem.start.resize(n);
  for (std::size_t i = 0; i < n; ++i) problem.start[i] = (options.variables[i].start - options.variables[i].lower) / range[i];
  std::vector<int> limited;  // j: joint j's torque limit; 2 + j: its velocity limit
  for (int j = 0; j < 2; ++j)
    if (std::isfinite(options.tau_max[j])) limited.push_back(j);
  for (int j = 0; j < 2; ++j)
    if (std::isfinite(options.dq_max[j])) limited.push_back(2 + j);
  for (int j = 0; j < 2; ++j)
    if (std::isfinite(options.overshoot_max[j])) limited.push_back(4 + j);

  std::unique_ptr<SmoothTuning> smooth;
  SmoothContext smooth_context{nullptr, &options, &r.history, {}, false, nullptr};
  SmoothContext* active = &smooth_context;  // the callbacks' context (a restoration round swaps it)
  if (options.uses_smooth_evaluator(base)) {
    // Gradients with respect to u in [0, 1]: dx/du = upper - lower.
    smooth = std::make_unique<SmoothTuning>(base, sim_options, options);
    smooth_context.smooth = smooth.get();
    problem.m = smooth->constraint_count();
    problem.objective = [&](const double* u, double* grad) {
      try {
        const SmoothTuning::Value& v = smooth_evaluate(*active, u, grad != nullptr);
        if (grad != nullptr)
          for (std::size_t k = 0; k < n; ++k) grad[k] = v.gradient[k] * range[k];
        return v.objective;
      } catch (...) {
        if (grad != nullptr) std::fill(grad, grad + n, 0.0);
        return 1e6;
      }
    };
    problem.constraints = [&](const double* u, double* c, double* jac) {
      try {
        const SmoothTuning::Value& v = smooth_evaluate(*active, u, jac != nullptr);
        std::copy(v.constraints.begin(), v.constraints.end(), c);
        if (jac != nullptr)
          for (std::size_t i = 0; i < problem.m; ++i)
            for (std::size_t k = 0; k < n; ++k) jac[i * n + k] = v.jacobian[i * n + k] * range[k];
      } catch (...) {
        std::fill(c, c + problem.m, 1.0);
        if (jac != nullptr) std::fill(jac, jac + problem.m * n, 0.0);
      }
    };
  } else {
    problem.m = limited.size();
    problem.objective = [&](const double* u, double*) { return simulated_objective(context, u); };
    problem.constraints = [&](const double* u, double* c, double*) { simulated_constraints(context, limited, u, c); };
  }

  OptimizerOptions oo;
  oo.algorithm = options.algorithm;
  oo.local = options.local_algorithm(base);
  oo.max_evaluations = options.max_evaluations;
  oo.global_evaluations = options.global_evaluations;
  oo.seed = options.seed;
  oo.xtol_rel = options.xtol_rel;
  if (smooth) oo.constraint_tol = 0.0;  // the sampled constraints carry their own margin
  const OptimizerOutcome outcome = minimize(problem, oo);
  r.algorithm = outcome.algorithm;
  r.stopping_reason = outcome.stopping_reason;
  r.global_stopping_reason = outcome.global_stopping_reason;

  // COBYLA (and the sampled constraints) may end at an infeasible point: return the best
  // feasible evaluation instead.
  const Evaluation* best = nullptr;
  for (const Evaluation& e : r.history) {
    bool feasible = e.status == sim::Status::success;
    for (int j = 0; j < 2; ++j)
      feasible = feasible && (!std::isfinite(options.tau_max[j]) || e.peak_torque[j] <= options.tau_max[j]) &&
                 (!std::isfinite(options.dq_max[j]) || e.peak_velocity[j] <= options.dq_max[j]) &&
                 (!std::isfinite(options.overshoot_max[j]) || e.overshoot[j] <= options.overshoot_max[j]);
    if (feasible && (best == nullptr || e.objective < best->objective)) best = &e;
  }
  r.x = best != nullptr ? best->x : unscale(options.variables, outcome.u.data());
  r.evaluations = static_cast<int>(r.history.size());
  const int per_evaluation = robust == nullptr ? 1 : static_cast<int>(robust->samples);
  r.simulations = smooth ? smooth->runs() : r.evaluations * per_evaluation;
  r.gradient_evaluations = smooth ? smooth->gradient_runs() : 0;
  // The independent re-check: a fresh simulator at the returned point (robust: the ensemble again).
  r.recheck = sim::simulate(apply(base, options.variables, r.x), sim_options);
  r.simulations += 1 + (robust == nullptr ? 0 : per_evaluation);
  // Feasibility restoration: the sampled constraints can miss a peak between two samples. When the
  // re-check finds a limit exceeded, that sampled limit is backed off by the ratio of the limit to
  // the re-checked peak and the local algorithm refines again from the returned point, at most
  // three times; each round's best point is re-checked like the first.
  std::vector<std::unique_ptr<SmoothTuning>> restorations;
  std::vector<std::unique_ptr<TuningOptions>> backed_off;
  for (int round = 0; smooth && r.recheck.ok() && round < 3; ++round) {
    auto backed = std::make_unique<TuningOptions>(round == 0 ? options : *backed_off.back());
    bool violated = false;
    for (int j = 0; j < 2; ++j) {
      const double pt = r.recheck.metrics.peak_abs_torque[j], pv = r.recheck.metrics.peak_abs_velocity[j];
      if (std::isfinite(options.tau_max[j]) && pt > options.tau_max[j]) {
        backed->tau_max[j] *= options.tau_max[j] / pt * (1.0 - 1e-9);
        violated = true;
      }
      if (std::isfinite(options.dq_max[j]) && pv > options.dq_max[j]) {
        backed->dq_max[j] *= options.dq_max[j] / pv * (1.0 - 1e-9);
        violated = true;
      }
    }
    if (!violated) break;
    restorations.push_back(std::make_unique<SmoothTuning>(base, sim_options, *backed));
    backed_off.push_back(std::move(backed));
    const TuningOptions& b = *backed_off.back();
    SmoothContext round_context{restorations.back().get(), &b, &r.history, {}, false, nullptr};
    active = &round_context;
    const std::size_t first = r.history.size();
    Problem again = problem;
    for (std::size_t i = 0; i < n; ++i) again.start[i] = (r.x[i] - options.variables[i].lower) / range[i];
    OptimizerOptions local = oo;
    local.algorithm = oo.local;
    minimize(again, local);
    active = &smooth_context;
    const Evaluation* round_best = nullptr;
    for (std::size_t k = first; k < r.history.size(); ++k) {
      const Evaluation& e = r.history[k];
      bool feasible = e.status == sim::Status::success;
      for (int j = 0; j < 2; ++j)
        feasible = feasible && (!std::isfinite(b.tau_max[j]) || e.peak_torque[j] <= b.tau_max[j]) &&
                   (!std::isfinite(b.dq_max[j]) || e.peak_velocity[j] <= b.dq_max[j]);
      if (feasible && (round_best == nullptr || e.objective < round_best->objective)) round_best = &e;
    }
    r.simulations += restorations.back()->runs();
    r.gradient_evaluations += restorations.back()->gradient_runs();
    r.evaluations = static_cast<int>(r.history.size());
    if (round_best == nullptr) break;
    r.x = round_best->x;
    r.recheck = sim::simulate(apply(base, options.variables, r.x), sim_options);
    ++r.simulations;
    r.restorations = round + 1;
  }
  Vec2 peak = r.recheck.metrics.peak_abs_torque;
  if (robust == nullptr) {
    r.objective = r.recheck.ok() ? objective_value(options.objective, r.recheck.metrics) : kInf;
    if (options.effort_weight > 0.0 && r.recheck.ok()) {
      // The simulator has no effort integral: a fresh smooth evaluation, without sensitivities.
      sim::SmoothEvaluator fresh(sim_options, {}, 1);
      const sim::SmoothResult& s = fresh.run(apply(base, options.variables, r.x), false);
      ++r.simulations;
      r.objective = s.ok() ? r.objective + options.effort_weight * s.effort.sum() : kInf;
    }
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
  for (int j = 0; j < 2; ++j) {
    if (!std::isfinite(options.dq_max[j]) || robust != nullptr) continue;
    const double ratio = r.recheck.metrics.peak_abs_velocity[j] / options.dq_max[j];
    r.max_violation = std::max(r.max_violation, ratio - 1.0);
    if (ratio > 1.0 - 1e-2) r.active.push_back(std::string("dq_max").append(std::to_string(j + 1)).append(" (within 1 % of its limit)"));
  }
  for (int j = 0; j < 2; ++j) {
    if (!std::isfinite(options.overshoot_max[j]) || robust != nullptr) continue;
    const double ratio = r.recheck.metrics.max_abs_error_phase[static_cast<int>(trajectory::Phase::hold)][j] /
                         options.overshoot_max[j];
    r.max_violation = std::max(r.max_violation, ratio - 1.0);
    if (ratio > 1.0 - 1e-2)
      r.active.push_back(std::string("overshoot_max").append(std::to_string(j + 1)).append(" (within 1 % of its limit)"));
  }
  r.feasible = r.recheck.ok() && r.max_violation <= 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const Variable& v = options.variables[i];
    if (at_lower_bound(v, r.x[i])) r.active.push_back(v.name + " at its lower bound");
    if (at_upper_bound(v, r.x[i])) r.active.push_back(v.name + " at its upper bound");
  }
  r.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_time).count();
  return r;
}
}  // namespace

TuningResult tune(const sim::Scenario& base, const sim::SimOptions& sim_options, const TuningOptions& options) {
  return optimize(base, sim_options, options, nullptr);
}

bool chance_constraint_holds(const RobustVerification& v, const Vec2& tau_max, int j, double limit) {
  return !std::isfinite(tau_max[j]) || v.torque_exceedance[j].ci95.high <= limit;
}

bool chance_constraint_demonstrated(const RobustVerification& v, const Vec2& tau_max, double alpha) {
  return chance_constraint_holds(v, tau_max, 0, alpha) && chance_constraint_holds(v, tau_max, 1, alpha);
}

namespace {

// The gains x on `samples` draws of the robust ensemble with design seed `seed` (Monte Carlo).
RobustVerification check_on_ensemble(const sim::Scenario& base, const sim::SimOptions& sim_options,
                                     const TuningOptions& options, const RobustTuning& robust,
                                     const std::vector<double>& x, std::uint64_t seed, std::size_t samples,
                                     std::vector<double> (*peaks_out)[2] = nullptr) {
  robust::CampaignOptions co;
  co.samples = samples;
  co.seed = seed;
  co.design = robust::DesignKind::monte_carlo;
  co.threads = robust.threads;
  const robust::Campaign c = robust::run_campaign(apply(base, options.variables, x), sim_options, robust.uncertain, co,
                                                  nullptr, robust.correlated ? &*robust.correlated : nullptr);
  RobustVerification v;
  v.samples = c.samples.size();
  v.failures = c.failures;
  std::vector<double> objective, peaks[2];
  for (const robust::SampleResult& r : c.samples) {
    // A failed sample exceeds every limit: it is kept in the exceedance counts.
    const bool ok = r.status == sim::Status::success;
    if (ok) objective.push_back(objective_value(options.objective, r.metrics));
    for (int j = 0; j < 2; ++j) peaks[j].push_back(ok ? r.metrics.peak_abs_torque[j] : kInf);
  }
  if (!objective.empty()) {  // the empirical quantile and its order-statistic interval
    std::sort(objective.begin(), objective.end());
    const std::size_t n = objective.size();
    v.objective_quantile = sorted_quantile(objective, robust.quantile);
    if (const auto ci = robust::quantile_order_statistics(n, robust.quantile))
      v.objective_quantile_ci95 = {objective[ci->first], objective[ci->second]};
  }
  for (int j = 0; j < 2; ++j) {
    std::vector<double> finite_peaks;  // exceedance() takes finite values: a failure counts as 1e300
    for (double p : peaks[j]) finite_peaks.push_back(std::isfinite(p) ? p : 1e300);
    v.torque_exceedance[j] = robust::exceedance(finite_peaks, options.tau_max[j]);
  }
  if (peaks_out != nullptr)
    for (int j = 0; j < 2; ++j) (*peaks_out)[j] = std::move(peaks[j]);
  return v;
}

}  // namespace

TuningResult tune_robust(const sim::Scenario& base, const sim::SimOptions& sim_options, const TuningOptions& options,
                         const RobustTuning& robust) {
  require(robust.samples >= 8, "tuning", "ensemble_samples", static_cast<double>(robust.samples), "must be >= 8");
  require(robust.quantile > 0.0 && robust.quantile < 1.0, "tuning", "quantile", robust.quantile, "must be in (0, 1)");
  require(robust.alpha > 0.0 && robust.alpha < 1.0, "tuning", "alpha", robust.alpha, "must be in (0, 1)");
  require(robust.backoff_rounds >= 0, "tuning", "backoff_rounds", robust.backoff_rounds, "must be >= 0");
  const auto start_time = std::chrono::steady_clock::now();
  TuningOptions design = options;  // its tau_max is the design limit, backed off round by round
  RobustTuning design_robust = robust;  // its alpha is the exceedance allowed on the tuning ensemble
  TuningResult r = optimize(base, sim_options, design, &design_robust);
  std::vector<Evaluation> history = std::move(r.history);
  int evaluations = r.evaluations, simulations = r.simulations;
  for (int round = 0; round < robust.backoff_rounds; ++round) {
    BackoffRound b;
    b.design_limit = design.tau_max;
    b.design_alpha = design_robust.alpha;
    b.x = r.x;
    std::vector<double> peaks[2];
    b.calibration = check_on_ensemble(base, sim_options, options, robust, r.x, robust.seed + 2,
                                      robust.verification_samples, &peaks);
    simulations += static_cast<int>(robust.verification_samples);
    b.met = true;
    Vec2 next = design.tau_max;
    for (int j = 0; j < 2; ++j) {
      // Accepted with a margin: a fresh ensemble's estimate scatters too, and must also land below alpha.
      if (chance_constraint_holds(b.calibration, options.tau_max, j, kCalibrationMargin * robust.alpha)) continue;
      b.met = false;
      // Scale the design limit so that the calibration's (1 - alpha/2) quantile would meet tau_max.
      std::sort(peaks[j].begin(), peaks[j].end());
      const double q = sorted_quantile(peaks[j], 1.0 - 0.5 * robust.alpha);
      next[j] = std::isfinite(q) && q > 0.0 ? design.tau_max[j] * std::min(0.99, options.tau_max[j] / q)
                                            : 0.5 * design.tau_max[j];
    }
    r.backoff.push_back(b);
    if (b.met || round + 1 == robust.backoff_rounds) break;  // the result is always a checked one
    design.tau_max = next;
    // The quantile form over the tuning ensemble overfits its draws: each round also halves the
    // exceedance allowed there (for 32 draws, round 2 constrains their maximum).
    design_robust.alpha *= 0.5;
    for (std::size_t i = 0; i < design.variables.size(); ++i) design.variables[i].start = r.x[i];  // warm start
    std::vector<BackoffRound> rounds = std::move(r.backoff);
    r = optimize(base, sim_options, design, &design_robust);
    r.backoff = std::move(rounds);
    history.insert(history.end(), r.history.begin(), r.history.end());
    evaluations += r.evaluations;
    simulations += r.simulations;
  }
  r.history = std::move(history);
  r.evaluations = evaluations;
  r.simulations = simulations;
  r.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_time).count();
  return r;
}

Landscape objective_landscape(const sim::Scenario& base, const sim::SimOptions& sim_options,
                              const TuningOptions& options, int points, int threads) {
  require(options.variables.size() == 2, "tuning", "variables", static_cast<double>(options.variables.size()),
          "a landscape needs exactly two decision variables");
  require(points >= 2, "tuning", "landscape_points", points, "must be >= 2");
  Landscape l;
  const auto grid = [&](const Variable& v) {
    std::vector<double> g(static_cast<std::size_t>(points));
    for (int i = 0; i < points; ++i) g[i] = v.lower + (v.upper - v.lower) * i / (points - 1);
    return g;
  };
  l.x = grid(options.variables[0]);
  l.y = grid(options.variables[1]);
  const std::size_t n = l.x.size() * l.y.size();
  l.objective.assign(n, kInf);
  l.feasible.assign(n, 0);
  robust::parallel_for(n, threads, sim_options, [&](std::size_t i, sim::Simulator& simulator) {
    const std::vector<double> x = {l.x[i / l.y.size()], l.y[i % l.y.size()]};
    const sim::SimSummary s = simulator.run(apply(base, options.variables, x));
    if (!s.ok()) return;
    l.objective[i] = objective_value(options.objective, s.metrics);
    bool ok = true;
    for (int j = 0; j < 2; ++j) ok = ok && (!std::isfinite(options.tau_max[j]) || s.metrics.peak_abs_torque[j] <= options.tau_max[j]);
    l.feasible[i] = ok ? 1 : 0;
  });
  return l;
}

RobustVerification verify_robust(const sim::Scenario& base, const sim::SimOptions& sim_options,
                                 const TuningOptions& options, const RobustTuning& robust, const std::vector<double>& x) {
  return check_on_ensemble(base, sim_options, options, robust, x, robust.seed + 1, robust.verification_samples);
}

}  // namespace flgrip::tune

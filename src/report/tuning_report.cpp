#include "report/tuning_report.hpp"

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/error.hpp"
#include "core/version.hpp"

namespace flgrip::report {
namespace {

std::string fmt(double v, const char* f = "%.4g") {
  if (!std::isfinite(v)) return "n/a";
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

nlohmann::json limit(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

}  // namespace

double objective_value(tune::Objective objective, const sim::Metrics& m) {
  switch (objective) {
    case tune::Objective::rms_error: return m.rms_error.sum();
    case tune::Objective::max_error: return m.max_abs_error.sum();
    case tune::Objective::final_error: return m.final_error.sum();
    case tune::Objective::ise: return m.ise.sum();
  }
  return kInf;
}

std::string tuned_ini(const TuningRun& run) {
  const tune::TuningResult& r = run.result;
  std::ostringstream ini;
  ini << "# Tuned by flgrip " << version() << " (study '" << run.study_name << "', " << tune::to_string(run.options.objective)
      << " " << fmt(r.objective, "%.6g") << " rad, " << (r.feasible ? "feasible" : "INFEASIBLE") << ").\n"
      << "# Include it in a later study ([study] include = <this file>).\n\n[controller]\ngains = direct\n";
  for (int j = 0; j < 2; ++j)
    ini << "kp" << j + 1 << " = " << format_number(run.tuned.controller.gains.kp[j]) << "\nkd" << j + 1 << " = "
        << format_number(run.tuned.controller.gains.kd[j]) << "\n";
  ini << "\n[trajectory]\nta = " << format_number(run.tuned.reference.Ta()) << "\n";
  return ini.str();
}

std::string tuning_history_csv(const TuningRun& run) {
  std::string history = "evaluation";
  for (const tune::Variable& v : run.options.variables) history.append(",").append(v.name);
  history += ",objective,peak_abs_torque1,peak_abs_torque2,status\n";
  for (std::size_t k = 0; k < run.result.history.size(); ++k) {
    const tune::Evaluation& e = run.result.history[k];
    history += std::to_string(k);
    for (double x : e.x) history.append(",").append(format_number(x));
    history.append(",").append(format_number(e.objective)).append(",").append(format_number(e.peak_torque[0]));
    history.append(",").append(format_number(e.peak_torque[1])).append(",").append(sim::to_string(e.status)).append("\n");
  }
  return history;
}

std::string tuning_summary_json(const TuningRun& run) {
  const tune::TuningResult& r = run.result;
  nlohmann::json variables = nlohmann::json::object();
  for (std::size_t i = 0; i < run.options.variables.size(); ++i) {
    const tune::Variable& v = run.options.variables[i];
    variables[v.name] = {{"value", r.x[i]}, {"lower", v.lower}, {"upper", v.upper}, {"start", v.start}};
  }
  const sim::Metrics& tuned = r.recheck.metrics;
  const sim::Metrics& before = run.study_gains.metrics;
  const nlohmann::json j = {
      {"flgrip_version", std::string(version())},
      {"study", run.study_name},
      {"objective", std::string(tune::to_string(run.options.objective))},
      {"value", limit(r.objective)},
      {"variables", variables},
      {"feasible", r.feasible},
      {"max_violation", r.max_violation},
      {"active", r.active},
      {"algorithm", r.algorithm},
      {"stopping_reason", r.stopping_reason},
      {"global_stopping_reason", r.global_stopping_reason.empty() ? nlohmann::json(nullptr) : nlohmann::json(r.global_stopping_reason)},
      {"seed", run.options.seed},
      {"evaluations", r.evaluations},
      {"simulations", r.simulations},  // the independent re-check included
      {"gradient_evaluations", r.gradient_evaluations},
      {"restorations", r.restorations},
      {"effort_weight", run.options.effort_weight},
      {"time_s", r.time_s},
      {"tau_max", {limit(run.options.tau_max[0]), limit(run.options.tau_max[1])}},
      {"dq_max", {limit(run.options.dq_max[0]), limit(run.options.dq_max[1])}},
      {"overshoot_max", {limit(run.options.overshoot_max[0]), limit(run.options.overshoot_max[1])}},
      {"tuned",
       {{"kp", {run.tuned.controller.gains.kp[0], run.tuned.controller.gains.kp[1]}},
        {"kd", {run.tuned.controller.gains.kd[0], run.tuned.controller.gains.kd[1]}},
        {"ta", run.tuned.reference.Ta()},
        {"peak_abs_torque", {tuned.peak_abs_torque[0], tuned.peak_abs_torque[1]}},
        {"peak_abs_velocity", {tuned.peak_abs_velocity[0], tuned.peak_abs_velocity[1]}},
        {"torque_margin", {limit(run.options.tau_max[0] - tuned.peak_abs_torque[0]),
                           limit(run.options.tau_max[1] - tuned.peak_abs_torque[1])}}}},
      {"study_gains",
       {{"value", run.study_gains.ok() ? limit(objective_value(run.options.objective, before)) : nlohmann::json(nullptr)},
        {"peak_abs_torque", {before.peak_abs_torque[0], before.peak_abs_torque[1]}}}},
  };
  nlohmann::json out = j;
  if (run.robust != nullptr && run.verified != nullptr && run.verified_study != nullptr) {
    const auto check = [&](const tune::RobustVerification& v) {
      nlohmann::json e = nlohmann::json::array();
      for (int k = 0; k < 2; ++k)
        e.push_back({{"probability", limit(v.torque_exceedance[k].probability)},
                     {"wilson_ci95", {limit(v.torque_exceedance[k].ci95.low), limit(v.torque_exceedance[k].ci95.high)}}});
      return nlohmann::json{{"samples", v.samples},
                            {"failures", v.failures},
                            {"objective_quantile", limit(v.objective_quantile)},
                            {"objective_quantile_ci95", {limit(v.objective_quantile_ci95.low), limit(v.objective_quantile_ci95.high)}},
                            {"torque_exceedance", e}};
    };
    out["robust"] = {{"ensemble_samples", run.robust->samples},
                     {"quantile", run.robust->quantile},
                     {"alpha", run.robust->alpha},
                     {"seed", run.robust->seed},
                     {"fresh_ensemble", {{"tuned", check(*run.verified)}, {"study_gains", check(*run.verified_study)}}}};
  }
  return out.dump(2) + "\n";
}

std::string tuning_markdown(const TuningRun& run) {
  const tune::TuningResult& r = run.result;
  const double before = run.study_gains.ok() ? objective_value(run.options.objective, run.study_gains.metrics) : NAN;
  std::ostringstream md;
  md << "# Tuning report: " << run.study_name << "\n\n**Headline.** ";
  for (std::size_t i = 0; i < run.options.variables.size(); ++i)
    md << (i ? ", " : "") << run.options.variables[i].name << " = " << fmt(r.x[i], "%.5g");
  if (run.robust != nullptr && run.verified != nullptr && run.verified_study != nullptr) {
    const tune::RobustVerification &v = *run.verified, &w = *run.verified_study;
    md << ": on a fresh ensemble of " << v.samples << " mismatched grippers the " << fmt(100.0 * run.robust->quantile, "%.3g")
       << " % quantile of " << tune::to_string(run.options.objective) << " is " << fmt(v.objective_quantile * 1e3)
       << " mrad against " << fmt(w.objective_quantile * 1e3) << " mrad with the study's gains ("
       << fmt(100.0 * (1.0 - v.objective_quantile / w.objective_quantile), "%.3g") << " % lower).";
    for (int k = 0; k < 2; ++k) {
      if (!std::isfinite(run.options.tau_max[k])) continue;
      const robust::Exceedance& e = v.torque_exceedance[k];
      const bool met = e.ci95.high <= run.robust->alpha;
      md << " Joint " << k + 1 << " exceeds its torque limit in " << fmt(100.0 * e.probability, "%.3g") << " % of them (Wilson 95 % ["
         << fmt(100.0 * e.ci95.low, "%.3g") << ", " << fmt(100.0 * e.ci95.high, "%.3g") << "] %): the chance constraint of "
         << fmt(100.0 * run.robust->alpha, "%.3g") << " % is " << (met ? "met" : "**not demonstrated**")
         << (met ? "" : " (a larger tuning ensemble or a smaller alpha during tuning would give the margin)") << ".";
    }
    md << " Active on the tuning ensemble: ";
  } else {
    md << " give " << tune::to_string(run.options.objective) << " " << fmt(r.objective * 1e3) << " mrad (the study's gains: "
       << fmt(before * 1e3) << " mrad), " << (r.feasible ? "within" : "**violating**") << " the torque limits (peak "
       << fmt(r.recheck.metrics.peak_abs_torque[0] * 1e3) << " and " << fmt(r.recheck.metrics.peak_abs_torque[1] * 1e3)
       << " mN m). Active: ";
  }
  if (r.active.empty()) md << "none (an interior optimum)";
  for (std::size_t i = 0; i < r.active.size(); ++i) md << (i ? "; " : "") << r.active[i];
  md << ".\n\n" << r.algorithm << ": " << r.evaluations << " evaluations, " << r.simulations << " simulations ("
     << r.gradient_evaluations << " with forward sensitivities), " << fmt(r.time_s, "%.3g")
     << " s, stopped: " << r.stopping_reason << ". The returned point is the best feasible evaluation, re-checked by an "
     << "independent simulation (largest relative violation " << fmt(r.max_violation, "%.2g") << "). `tuned.ini` carries "
     << "the gains and Ta into a later study; `history.csv` has every evaluation.\n\n"
     << "The paper's nominal case is gravity dominated: higher gains always track better, so unless a limit binds "
     << "(torque, sampling, noise, model mismatch) the optimum sits on the gain bounds.\n";
  if (run.robust != nullptr && run.verified != nullptr && run.verified_study != nullptr) {
    const tune::RobustVerification &v = *run.verified, &w = *run.verified_study;
    md << "\n## Robust tuning\n\nEvery candidate was simulated on the same " << run.robust->samples
       << " draws of the uncertain parameters (common random numbers); the objective is their "
       << fmt(100.0 * run.robust->quantile, "%.3g") << " % quantile, and each torque limit may be exceeded with "
       << "probability at most " << fmt(run.robust->alpha, "%.3g") << ". On a fresh, independent ensemble of " << v.samples
       << " draws:\n\n| gains | objective quantile [mrad] (95 % CI) | P(peak tau1 > limit) (Wilson 95 %) | "
          "P(peak tau2 > limit) |\n|---|---|---|---|\n";
    for (const auto& [name, c] : {std::pair<const char*, const tune::RobustVerification*>{"tuned", &v}, {"study's", &w}}) {
      md << "| " << name << " | " << fmt(1e3 * c->objective_quantile) << " (" << fmt(1e3 * c->objective_quantile_ci95.low)
         << ", " << fmt(1e3 * c->objective_quantile_ci95.high) << ") |";
      for (int k = 0; k < 2; ++k)
        md << " " << fmt(c->torque_exceedance[k].probability, "%.3g") << " (" << fmt(c->torque_exceedance[k].ci95.low, "%.3g")
           << ", " << fmt(c->torque_exceedance[k].ci95.high, "%.3g") << ") |";
      md << "\n";
    }
  }
  return md.str();
}

}  // namespace flgrip::report

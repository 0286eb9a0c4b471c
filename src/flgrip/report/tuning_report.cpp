#include "flgrip/report/tuning_report.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "flgrip/core/error.hpp"
#include "flgrip/core/version.hpp"
#include "flgrip/report/format.hpp"
#include "flgrip/report/plots.hpp"
#include "flgrip/sim/quantities.hpp"
#include "flgrip/tune/findings.hpp"

namespace flgrip::report {
namespace {

nlohmann::json limit(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

}  // namespace

Flags tuning_flags(const TuningRun& run) {
  return flags_of("tune", tune::tuning_findings(run.options, run.result, run.robust, run.verified));
}

std::string tuned_ini(const TuningRun& run) {
  const tune::TuningResult& r = run.result;
  std::ostringstream ini;
  ini << "# Tuned by flgrip " << version() << " (study '" << run.study_name << "', " << tune::to_string(run.options.objective)
      << " " << fmt(r.objective, "%.6g") << " rad, " << (r.feasible ? "feasible" : "INFEASIBLE") << ").\n"
      << "# Include it in a later study ([study] include = <this file>).\n\n[controller]\ngains = direct\n";
  // The control law's own parameters by their study keys (section.key), in their sections.
  std::map<std::string, std::string> law;
  for (const sim::Quantity* q : sim::law_parameter_quantities()) {
    const std::string key(q->study_key);
    const std::size_t dot = key.find('.');
    law[key.substr(0, dot)] += key.substr(dot + 1) + " = " + format_number(q->get(run.tuned)) + "\n";
  }
  for (int j = 0; j < 2; ++j)
    ini << "kp" << j + 1 << " = " << format_number(run.tuned.controller.gains.kp[j]) << "\nkd" << j + 1 << " = "
        << format_number(run.tuned.controller.gains.kd[j]) << "\n";
  ini << law["controller"] << "\n[trajectory]\nta = " << format_number(run.tuned.reference.Ta()) << "\n"
      << law["trajectory"];
  for (const auto& [section, lines] : law)
    if (section != "controller" && section != "trajectory") ini << "\n[" << section << "]\n" << lines;
  return ini.str();
}

namespace {
// The header line of history.csv (no newline): the one place its columns are named.
std::string history_header(const TuningRun& run) {
  std::string history = "evaluation";
  for (const tune::Variable& v : run.options.variables) history.append(",").append(v.name);
  return history + ",objective,peak_abs_torque1,peak_abs_torque2,status,feasible,best_feasible";
}
}  // namespace

std::string tuning_history_csv(const TuningRun& run) {
  std::string history = history_header(run) + "\n";
  double best = kInf;
  for (std::size_t k = 0; k < run.result.history.size(); ++k) {
    const tune::Evaluation& e = run.result.history[k];
    bool feasible = e.status == sim::Status::success;
    for (int j = 0; j < 2; ++j)
      feasible = feasible && (!std::isfinite(run.options.tau_max[j]) || e.peak_torque[j] <= run.options.tau_max[j]);
    if (feasible) best = std::min(best, e.objective);
    history += std::to_string(k);
    for (double x : e.x) history.append(",").append(format_number(x));
    history.append(",").append(format_number(e.objective)).append(",").append(format_number(e.peak_torque[0]));
    history.append(",").append(format_number(e.peak_torque[1])).append(",").append(sim::to_string(e.status));
    history.append(feasible ? ",1," : ",0,").append(std::isfinite(best) ? format_number(best) : "").append("\n");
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
      {"flags", flags_json(tuning_flags(run))},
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
       {{"value", run.study_gains.ok() ? limit(tune::objective_value(run.options.objective, before)) : nlohmann::json(nullptr)},
        {"peak_abs_torque", {before.peak_abs_torque[0], before.peak_abs_torque[1]}},
        {"torque_margin", {limit(run.options.tau_max[0] - before.peak_abs_torque[0]),
                           limit(run.options.tau_max[1] - before.peak_abs_torque[1])}}}},
  };
  nlohmann::json out = j;
  sim::TuningPoint point = sim::tuning_point(run.tuned);
  for (const sim::Quantity* q : sim::law_parameter_quantities())  // the law's own, by name
    out["tuned"][std::string(q->name)] = q->coordinate(point);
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
    nlohmann::json rounds = nlohmann::json::array();
    for (const tune::BackoffRound& b : r.backoff)
      rounds.push_back({{"design_tau_max", {limit(b.design_limit[0]), limit(b.design_limit[1])}},
                        {"design_alpha", b.design_alpha},
                        {"x", b.x},
                        {"calibration", check(b.calibration)},
                        {"met", b.met}});
    out["robust"] = {{"ensemble_samples", run.robust->samples},
                     {"quantile", run.robust->quantile},
                     {"alpha", run.robust->alpha},
                     {"seed", run.robust->seed},
                     {"correlated", run.robust->correlated ? nlohmann::json(run.robust->correlated->names) : nlohmann::json(nullptr)},
                     {"backoff", rounds},
                     {"fresh_ensemble", {{"tuned", check(*run.verified)}, {"study_gains", check(*run.verified_study)}}}};
  }
  return out.dump(2) + "\n";
}

std::string landscape_csv(const TuningRun& run) {
  const tune::Landscape& l = *run.landscape;
  std::string csv = run.options.variables[0].name + "," + run.options.variables[1].name + ",objective,feasible\n";
  for (std::size_t i = 0; i < l.x.size(); ++i) {
    for (std::size_t k = 0; k < l.y.size(); ++k) {
      const double v = l.objective[i * l.y.size() + k];
      csv.append(format_number(l.x[i])).append(",").append(format_number(l.y[k])).append(",");
      csv.append(std::isfinite(v) ? format_number(v) : "").append(l.feasible[i * l.y.size() + k] ? ",1\n" : ",0\n");
    }
    csv += "\n";  // a blank line between rows: gnuplot's grid format
  }
  return csv;
}

PlotSet make_tuning_plots(const OutputDir& dir, const TuningRun& run) {
  PlotSet set;
  std::ostringstream gp;
  gp << "# gnuplot script written by flgrip; rerun with: gnuplot plots.gp\n"
        "set datafile separator ','\nset datafile missing ''\nset key top right\nset grid\n";
  const auto figure = [&](const std::string& stem, const std::string& title, const std::string& body) {
    add_figure(gp, set, stem, title, body, /*enhanced=*/false);
  };
  const std::string header = history_header(run);
  const auto column = [&](const std::string& name) { return std::to_string(csv_column(header, name)); };
  const std::string c_obj = column("objective"), c_feasible = column("feasible"), c_best = column("best_feasible");
  std::string words = std::string(tune::to_string(run.options.objective));
  for (char& ch : words)
    if (ch == '_') ch = ' ';
  figure("convergence", "Convergence: every evaluation and the best feasible one so far",
         "set xlabel 'evaluation'\nset ylabel " + gnuplot_quote(words + " [mrad]") + "\nset logscale y\n"
         "plot 'history.csv' using 1:(column(" + c_feasible + ") == 1 ? column(" + c_obj + ")*1000 : 1/0) with points pt 7 ps 0.6 "
         "lc rgb '#1f77b4' title 'feasible', 'history.csv' using 1:(column(" + c_feasible + ") == 0 ? column(" + c_obj +
             ")*1000 : 1/0) with points pt 6 ps 0.6 lc rgb '#d62728' title 'infeasible', 'history.csv' using 1:(column(" +
             c_best + ")*1000) with steps lw 2 lc rgb 'black' title 'best feasible'\nunset logscale y");
  if (run.study_log != nullptr && run.tuned_log != nullptr) {
    dir.write("study.csv", trajectory_csv(*run.study_log));
    dir.write("tuned.csv", trajectory_csv(*run.tuned_log));
    for (int j = 1; j <= 2; ++j) {
      const std::string n = std::to_string(j), e = std::to_string(csv_column(trajectory_csv_header(), "e" + n)),
                        tau = std::to_string(csv_column(trajectory_csv_header(), "tau" + n));
      figure("errors_joint" + n, "Tracking error of joint " + n + ": study's gains and tuned gains",
             "set xlabel 't [s]'\nset ylabel 'e" + n + " [mrad]'\nplot 'study.csv' using 1:(column(" + e +
                 ")*1000) with lines lw 2 lc rgb '#7f7f7f' title \"study's gains\", 'tuned.csv' using 1:(column(" + e +
                 ")*1000) with lines lw 2 lc rgb '#1f77b4' title 'tuned'");
      std::string limits;
      if (std::isfinite(run.options.tau_max[j - 1])) {
        const std::string t = format_number(1e3 * run.options.tau_max[j - 1]);
        limits = ", " + t + " with lines dt 2 lw 2 lc rgb '#d62728' title 'limit', -" + t +
                 " with lines dt 2 lw 2 lc rgb '#d62728' notitle";
      }
      figure("torque_joint" + n, "Torque of joint " + n + " with its limit: study's gains and tuned gains",
             "set xlabel 't [s]'\nset ylabel 'tau" + n + " [mN m]'\nplot 'study.csv' using 1:(column(" + tau +
                 ")*1000) with lines lw 1 lc rgb '#7f7f7f' title \"study's gains\", 'tuned.csv' using 1:(column(" + tau +
                 ")*1000) with lines lw 1 lc rgb '#1f77b4' title 'tuned'" + limits);
    }
  }
  if (run.landscape != nullptr) {
    dir.write("landscape.csv", landscape_csv(run));
    const std::string a = run.options.variables[0].name, b = run.options.variables[1].name;
    gp << "$optimum << EOD\n" << format_number(run.result.x[0]) << "," << format_number(run.result.x[1]) << ",0\nEOD\n";
    figure("landscape", "Objective landscape (log10 of " + words + " [rad]; infeasible points crossed) and the optimizer's path",
           "set xlabel " + gnuplot_quote(a) + "\nset ylabel " + gnuplot_quote(b) + "\nset view map\nset palette rgbformulae 33,13,10\n"
           "set key opaque box top right\n"
           "set cblabel " + gnuplot_quote("log10 " + words) + "\n"
           "splot 'landscape.csv' using 1:2:(log10(column(3))) with pm3d notitle, "
           "'landscape.csv' using 1:2:(column(4) == 0 ? log10(column(3)) : 1/0) with points pt 1 ps 0.4 lc rgb 'black' "
           "title 'infeasible (torque limit exceeded)', 'history.csv' using " + column(a) + ":" + column(b) + ":(log10(column(" + c_obj + "))) with linespoints pt 7 ps 0.4 lc rgb 'white' "
           "title 'evaluations', $optimum using 1:2:3 with points pt 3 ps 2.5 lc rgb 'magenta' title 'optimum'\n"
           "unset view\nset key top right\n");
  }
  run_gnuplot_script(dir, gp.str(), set);
  return set;
}

std::string tuning_markdown(const TuningRun& run, const PlotSet& plots) {
  const tune::TuningResult& r = run.result;
  const double before = run.study_gains.ok() ? tune::objective_value(run.options.objective, run.study_gains.metrics) : NAN;
  std::ostringstream md;
  md << "# Tuning report: " << run.study_name << "\n\n" << flags_markdown(tuning_flags(run)) << "**Headline.** ";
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
      const bool met = tune::chance_constraint_holds(v, run.options.tau_max, k, run.robust->alpha);
      md << " Joint " << k + 1 << " exceeds its torque limit in " << fmt(100.0 * e.probability, "%.3g") << " % of them (Wilson 95 % ["
         << fmt(100.0 * e.ci95.low, "%.3g") << ", " << fmt(100.0 * e.ci95.high, "%.3g") << "] %): the chance constraint of "
         << fmt(100.0 * run.robust->alpha, "%.3g") << " % is " << (met ? "met" : "**not demonstrated**")
         << (met ? "" : " (more back-off rounds or a larger calibration ensemble would give the margin)") << ".";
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
    if (!r.backoff.empty()) {
      md << "\n### Back-off of the chance constraint\n\nThe quantile form of the chance constraint on " << run.robust->samples
         << " draws is a noisy estimate, so each round checks the optimum on a calibration ensemble of "
         << r.backoff.front().calibration.samples << " draws (its own seed, neither the tuning nor the verification "
         << "ensemble) and, where the Wilson upper end exceeds 0.8 alpha (a margin for the scatter of the fresh "
         << "ensemble's own estimate), lowers that joint's design limit so that the "
         << "calibration's (1 - alpha/2) quantile of peak torque would meet the real limit, and halves the exceedance "
         << "allowed on the tuning ensemble (whose quantile the optimizer otherwise overfits):\n\n"
         << "| round | design tau_max1 [mN m] | design tau_max2 [mN m] | design alpha | P(tau1 > limit) (Wilson 95 %) | "
            "P(tau2 > limit) (Wilson 95 %) | accepted |\n|---|---|---|---|---|---|---|\n";
      for (std::size_t i = 0; i < r.backoff.size(); ++i) {
        const tune::BackoffRound& b = r.backoff[i];
        md << "| " << i + 1 << " | " << fmt(1e3 * b.design_limit[0]) << " | " << fmt(1e3 * b.design_limit[1]) << " | "
           << fmt(b.design_alpha, "%.3g") << " |";
        for (int k = 0; k < 2; ++k) {
          const robust::Exceedance& e = b.calibration.torque_exceedance[k];
          md << " " << fmt(e.probability, "%.3g") << " (" << fmt(e.ci95.low, "%.3g") << ", " << fmt(e.ci95.high, "%.3g") << ") |";
        }
        md << " " << (b.met ? "yes" : "no") << " |\n";
      }
    }
  }
  md << "\n";
  if (!plots.made) md << "Figures: not made (" << plots.message << ").\n";
  else
    for (const PlotSet::Figure& f : plots.figures) md << "## " << f.title << "\n\n![" << f.title << "](" << f.stem << ".png)\n\n";
  return md.str();
}

TuningOutcome tuning_outcome(const TuningRun& run) {
  const tune::TuningResult& r = run.result;
  TuningOutcome t;
  std::map<std::string, double> by_name;  // in the order of summary.json's "variables" object
  for (std::size_t i = 0; i < run.options.variables.size(); ++i) by_name[run.options.variables[i].name] = r.x[i];
  for (const auto& [name, value] : by_name) {
    t.names.push_back(name);
    t.x.push_back(value);
  }
  t.kp = run.tuned.controller.gains.kp;
  t.kd = run.tuned.controller.gains.kd;
  t.ta = run.tuned.reference.Ta();
  t.law_parameters = run.tuned.controller.law_parameters;
  t.feasible = r.feasible;
  t.active = r.active;
  t.algorithm = r.algorithm;
  t.stopping_reason = r.stopping_reason;
  t.evaluations = r.evaluations;
  t.time_s = r.time_s;
  t.objective = std::isfinite(r.objective) ? r.objective : std::nan("");  // summary.json: null
  if (run.robust != nullptr && run.verified != nullptr && run.verified_study != nullptr) {
    t.fresh = *run.verified;
    t.fresh_study = *run.verified_study;
    t.backoff_rounds = r.backoff.size();
  }
  t.flags = tuning_flags(run);
  return t;
}

namespace {

nlohmann::json read_json(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path.string() + ": cannot open");
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path.string() + ": not JSON: " + e.what());
  }
}

// A number at `key` of `j`; null reads as NaN (the JSON form of "not available").
double get_number(const nlohmann::json& j, const char* key, const std::filesystem::path& file) {
  if (!j.is_object() || !j.contains(key) || !(j[key].is_number() || j[key].is_null()))
    throw InputError(file.string() + ": field " + key + ": missing or not a number");
  return j[key].is_null() ? std::nan("") : j[key].get<double>();
}

tune::RobustVerification read_check(const nlohmann::json& j, const std::filesystem::path& file) {
  tune::RobustVerification v;
  v.samples = static_cast<std::size_t>(get_number(j, "samples", file));
  v.failures = static_cast<std::size_t>(get_number(j, "failures", file));
  v.objective_quantile = get_number(j, "objective_quantile", file);
  const nlohmann::json& ci = j.at("objective_quantile_ci95");
  v.objective_quantile_ci95 = {ci[0].is_null() ? std::nan("") : ci[0].get<double>(),
                               ci[1].is_null() ? std::nan("") : ci[1].get<double>()};
  for (int k = 0; k < 2; ++k) {
    const nlohmann::json& e = j.at("torque_exceedance").at(k);
    v.torque_exceedance[k].probability = get_number(e, "probability", file);
    v.torque_exceedance[k].n = v.samples;
    v.torque_exceedance[k].ci95 = {e.at("wilson_ci95")[0].get<double>(), e.at("wilson_ci95")[1].get<double>()};
  }
  return v;
}

}  // namespace

TuningOutcome read_tuning_outcome(const std::filesystem::path& file) {
  const nlohmann::json j = read_json(file);
  TuningOutcome t;
  try {
    for (const auto& [name, v] : j.at("variables").items()) {
      t.names.push_back(name);
      t.x.push_back(v.at("value").get<double>());
    }
    const nlohmann::json& tuned = j.at("tuned");
    for (int k = 0; k < 2; ++k) {
      t.kp[k] = tuned.at("kp").at(k).get<double>();
      t.kd[k] = tuned.at("kd").at(k).get<double>();
    }
    t.ta = tuned.at("ta").get<double>();
    sim::TuningPoint point;
    for (const sim::Quantity* q : sim::law_parameter_quantities())
      q->coordinate(point) = tuned.at(std::string(q->name)).get<double>();
    t.law_parameters = point.law;
    t.feasible = j.at("feasible").get<bool>();
    t.active = j.at("active").get<std::vector<std::string>>();
    t.algorithm = j.at("algorithm").get<std::string>();
    t.stopping_reason = j.at("stopping_reason").get<std::string>();
    t.evaluations = j.at("evaluations").get<int>();
    t.time_s = j.at("time_s").get<double>();
    t.objective = get_number(j, "value", file);
    if (j.contains("robust")) {
      const nlohmann::json& fresh = j.at("robust").at("fresh_ensemble");
      t.fresh = read_check(fresh.at("tuned"), file);
      t.fresh_study = read_check(fresh.at("study_gains"), file);
      t.backoff_rounds = j.at("robust").at("backoff").size();
    }
  } catch (const nlohmann::json::exception& e) {
    throw InputError(file.string() + ": not a tune summary: " + e.what());
  }
  for (int k = 0; k < 2; ++k)
    require(std::isfinite(t.kp[k]) && t.kp[k] > 0.0 && std::isfinite(t.kd[k]) && t.kd[k] >= 0.0, file.string(),
            "tuned.kp", t.kp[k], "gains must be finite, kp > 0, kd >= 0");
  t.flags = read_flags(file, "tune");
  return t;
}

}  // namespace flgrip::report

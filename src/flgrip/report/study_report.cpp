#include "flgrip/report/study_report.hpp"

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <sstream>

#include "flgrip/core/error.hpp"
#include "flgrip/core/version.hpp"
#include "flgrip/report/format.hpp"
#include "flgrip/report/plots.hpp"
#include "flgrip/robust/campaign.hpp"
#include "flgrip/sim/quantities.hpp"

namespace flgrip::report {
namespace {

double parameter_of(model::Parameters p, const std::string& name) { return robust::plant_parameter(p, name); }

nlohmann::json number(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

// "value (low, high)" of a fresh-ensemble check, in mrad.
std::string quantile_text(const tune::RobustVerification& v) {
  return fmt(1e3 * v.objective_quantile) + " (" + fmt(1e3 * v.objective_quantile_ci95.low) + ", " +
         fmt(1e3 * v.objective_quantile_ci95.high) + ")";
}

std::string exceedance_text(const robust::Exceedance& e) {
  return fmt(100.0 * e.probability, "%.3g") + " % [" + fmt(100.0 * e.ci95.low, "%.3g") + ", " +
         fmt(100.0 * e.ci95.high, "%.3g") + "]";
}

std::string gains_text(const TuningOutcome& t) {
  std::ostringstream s;
  for (int j = 0; j < 2; ++j) {
    const double omega0 = std::sqrt(t.kp[j]);
    s << (j ? "; " : "") << "joint " << j + 1 << ": omega0 " << fmt(omega0) << " rad/s, zeta " << fmt(t.kd[j] / (2.0 * omega0))
      << " (Kp " << fmt(t.kp[j]) << ", Kd " << fmt(t.kd[j]) << ")";
  }
  s << "; Ta " << fmt(t.ta) << " s";
  sim::TuningPoint point;  // the control law's own parameters, by name
  point.law = t.law_parameters;
  for (const sim::Quantity* q : sim::law_parameter_quantities()) s << "; " << q->name << " " << fmt(q->coordinate(point));
  return s.str();
}

nlohmann::json check_json(const tune::RobustVerification& v) {
  nlohmann::json e = nlohmann::json::array();
  for (int k = 0; k < 2; ++k)
    e.push_back({{"probability", number(v.torque_exceedance[k].probability)},
                 {"wilson_ci95", {number(v.torque_exceedance[k].ci95.low), number(v.torque_exceedance[k].ci95.high)}}});
  return {{"samples", v.samples},
          {"failures", v.failures},
          {"objective_quantile", number(v.objective_quantile)},
          {"objective_quantile_ci95", {number(v.objective_quantile_ci95.low), number(v.objective_quantile_ci95.high)}},
          {"torque_exceedance", e}};
}

nlohmann::json tuning_json(const TuningOutcome& t) {
  nlohmann::json j = {{"variables", t.names}, {"x", t.x}, {"kp", {t.kp[0], t.kp[1]}}, {"kd", {t.kd[0], t.kd[1]}},
                      {"ta", t.ta}, {"feasible", t.feasible}, {"active", t.active}, {"algorithm", t.algorithm},
                      {"stopping_reason", t.stopping_reason}, {"evaluations", t.evaluations}, {"time_s", t.time_s}};
  sim::TuningPoint point;  // the control law's own parameters, by name
  point.law = t.law_parameters;
  for (const sim::Quantity* q : sim::law_parameter_quantities()) j[std::string(q->name)] = q->coordinate(point);
  return j;
}

nlohmann::json metrics_json(const sim::SimSummary& s) {
  const sim::Metrics& m = s.metrics;
  return {{"status", std::string(sim::to_string(s.status))},
          {"rms_error", {m.rms_error[0], m.rms_error[1]}},
          {"max_abs_error", {m.max_abs_error[0], m.max_abs_error[1]}},
          {"final_error", {m.final_error[0], m.final_error[1]}},
          {"peak_abs_torque", {m.peak_abs_torque[0], m.peak_abs_torque[1]}}};
}

}  // namespace

Flags study_flags(const StudyRun& run) {
  Flags flags = run.stage_flags;
  flags.insert(flags.end(), run.own_flags.begin(), run.own_flags.end());
  return flags;
}

std::string study_stopped_summary_json(const StudyRun& run) {
  const nlohmann::json j = {{"flgrip_version", std::string(version())},
                            {"study", run.study_name},
                            {"study_file", run.study_file},
                            {"completed", false},
                            {"flags", flags_json(study_flags(run))},
                            {"time_s", run.time_s},
                            {"stages", {"identify"}}};
  return j.dump(2) + "\n";
}

std::string study_stopped_markdown(const StudyRun& run) {
  std::ostringstream md;
  md << "# Gripper study: " << run.study_name << "\n\n" << flags_markdown(study_flags(run))
     << "The study stopped after its identification stage: no tuning or Monte-Carlo was run on an unusable estimate. "
     << "The stage's own report is [identify/report.md](identify/report.md). flgrip " << version() << ".\n";
  return md.str();
}

std::string study_summary_json(const StudyRun& run) {
  FLGRIP_DEMAND(run.identification != nullptr && run.robustness != nullptr);
  const nlohmann::json& estimates = run.identification->document;
  const nlohmann::json& robustness = run.robustness->summary;
  nlohmann::json identified = nlohmann::json::object();
  for (std::size_t i = 0; i < run.identified.size(); ++i) {
    const std::string& name = run.identified[i];
    nlohmann::json p = estimates.at("parameters").at(name);
    p["prior"] = parameter_of(run.prior, name);
    identified[name] = p;
  }
  nlohmann::json j = {
      {"flgrip_version", std::string(version())},
      {"study", run.study_name},
      {"study_file", run.study_file},
      {"completed", true},
      {"flags", flags_json(study_flags(run))},
      {"identified", identified},
      {"identification_ok", estimates.at("ok")},
      {"tuning",
       {{"objective", run.objective},
        {"tau_max", {number(run.tau_max[0]), number(run.tau_max[1])}},
        {"alpha", run.alpha},
        {"quantile", run.quantile},
        {"nominal", tuning_json(run.nominal)},
        {"robust", tuning_json(run.robust)},
        {"fresh_ensemble",
         {{"study_gains", run.robust.fresh_study ? check_json(*run.robust.fresh_study) : nlohmann::json(nullptr)},
          {"nominal", check_json(run.nominal_fresh)},
          {"robust", run.robust.fresh ? check_json(*run.robust.fresh) : nlohmann::json(nullptr)}}}}},
      {"chosen", {{"gains", run.chosen}, {"reason", run.choice_reason}}},
      {"tracking",
       {{"samples", robustness.at("samples")},
        {"failures", robustness.at("failures")},
        {"metrics", robustness.at("metrics")},
        {"specs", robustness.at("specs")}}},
      {"time_s", run.time_s},
      {"stages", {"identify", "tune-nominal", "tune-robust", "robustness"}},
  };
  if (run.truth_before && run.truth_after)
    j["true_gripper"] = {{"study_gains_prior_model", metrics_json(*run.truth_before)},
                         {"chosen_gains_identified_model", metrics_json(*run.truth_after)}};
  return j.dump(2) + "\n";
}

PlotSet make_study_plots(const OutputDir& dir, const StudyRun& run) {
  PlotSet set;
  if (run.truth_before_log == nullptr || run.truth_after_log == nullptr) {
    set.message = "the true gripper is unknown (measured data)";
    return set;
  }
  dir.write("true_before.csv", trajectory_csv(*run.truth_before_log));
  dir.write("true_after.csv", trajectory_csv(*run.truth_after_log));
  std::ostringstream gp;
  gp << "# gnuplot script written by flgrip; rerun with: gnuplot plots.gp\n"
        "set datafile separator ','\nset grid\nset key top right\nset xlabel 't [s]'\n";
  const auto figure = [&](const std::string& stem, const std::string& title, const std::string& body) {
    add_figure(gp, set, stem, title, body, /*enhanced=*/false);
  };
  std::string body = "set ylabel 'e [mrad]'\nset logscale y\nset yrange [1e-3:*]\nplot ";
  const char* before_colour[] = {"#7f7f7f", "#000000"};
  const char* after_colour[] = {"#1f77b4", "#ff7f0e"};
  for (int j = 1; j <= 2; ++j) {
    const std::string n = std::to_string(j), c = std::to_string(csv_column(trajectory_csv_header(), "e" + n));
    body += std::string(j > 1 ? ", " : "") + "'true_before.csv' using 1:(abs(column(" + c + "))*1000) with lines lw 2 lc rgb '" +
            before_colour[j - 1] + "' title '|e" + n + "|, study gains, prior model', " +
            "'true_after.csv' using 1:(abs(column(" + c + "))*1000) with lines lw 1 lc rgb '" + after_colour[j - 1] +
            "' title '|e" + n + "|, chosen gains, identified model'";
  }
  figure("true_gripper_errors", "The true gripper's tracking errors, before and after the study", body + "\nunset logscale y\nunset yrange");
  run_gnuplot_script(dir, gp.str(), set);
  return set;
}

std::string study_markdown(const StudyRun& run, const PlotSet& plots) {
  FLGRIP_DEMAND(run.identification != nullptr && run.robustness != nullptr);
  const nlohmann::json& estimates = run.identification->document;
  const nlohmann::json& robustness = run.robustness->summary;
  std::ostringstream md;
  md << "# Gripper study: " << run.study_name << "\n\n" << flags_markdown(study_flags(run));
  if (!run.description.empty()) md << run.description << "\n\n";

  // 1. What we identified, and how sure we are.
  const std::string source = estimates.value("data_source", std::string("?"));
  md << "## What we identified, and how sure we are\n\nFrom " << source << " (" << estimates.value("samples", 0)
     << " samples), " << (estimates.at("ok").get<bool>() ? "the fit converged" : "**the fit failed**") << ":\n\n"
     << "| parameter | before (controller's model) | identified | 95 % interval | std [%] |"
     << (run.truth ? " true gripper | error / std |" : "") << "\n|---|---|---|---|---|" << (run.truth ? "---|---|" : "")
     << "\n";
  for (const std::string& name : run.identified) {
    const nlohmann::json& p = estimates.at("parameters").at(name);
    const double value = p.at("value").get<double>(), std = p.at("std").get<double>();
    md << "| " << name << " | " << fmt(parameter_of(run.prior, name), "%.5g") << " | " << fmt(value, "%.5g") << " | ["
       << fmt(p.at("lower95").get<double>(), "%.5g") << ", " << fmt(p.at("upper95").get<double>(), "%.5g") << "] | "
       << fmt(100.0 * std / std::abs(value), "%.2g") << " |";
    if (run.truth) {
      const double truth = parameter_of(*run.truth, name);
      md << " " << fmt(truth, "%.5g") << " | " << fmt((value - truth) / std, "%+.2f") << " |";
    }
    md << "\n";
  }
  md << "\n";

  // 2. Which gains we chose, and why.
  const TuningOutcome& chosen = run.chosen == "robust" ? run.robust : run.nominal;
  md << "## The gains we chose, and why\n\n**" << (run.chosen == "robust" ? "Robustly" : "Nominally") << " tuned gains: "
     << gains_text(chosen) << ".** " << run.choice_reason << "\n\n";
  if (run.robust.fresh && run.robust.fresh_study) {
    const tune::RobustVerification& paper = *run.robust.fresh_study;
    md << "On a fresh ensemble of " << run.robust.fresh->samples << " grippers drawn from the identified uncertainty"
       << (run.extra_uncertainty.empty() ? "" : " and [uncertainty]") << " (P" << fmt(100.0 * run.quantile, "%.3g") << " of "
       << run.objective << " in mrad, 95 % interval; torque exceedance with its Wilson 95 % interval, limit alpha = "
       << fmt(100.0 * run.alpha, "%.3g") << " %):\n\n| gains | P" << fmt(100.0 * run.quantile, "%.3g") << " " << run.objective
       << " [mrad] | P(peak tau1 > " << fmt(1e3 * run.tau_max[0]) << " mN m) | P(peak tau2 > " << fmt(1e3 * run.tau_max[1])
       << " mN m) |\n|---|---|---|---|\n";
    const auto row = [&](const char* name, const tune::RobustVerification& v) {
      md << "| " << name << " | " << quantile_text(v) << " | " << exceedance_text(v.torque_exceedance[0]) << " | "
         << exceedance_text(v.torque_exceedance[1]) << " |\n";
    };
    row("study's (paper's) gains", paper);
    row("nominally tuned", run.nominal_fresh);
    row("robustly tuned", *run.robust.fresh);
    md << "\n";
  }

  // 3. How well the gripper will track.
  const nlohmann::json& m = robustness.at("metrics");
  md << "## How well the gripper will track\n\nMonte-Carlo over " << robustness.at("samples").get<std::size_t>()
     << " grippers drawn from the identified covariance" << (run.extra_uncertainty.empty() ? "" : " and [uncertainty]")
     << ", controller with the identified model and the chosen gains (" << robustness.at("failures").get<std::size_t>()
     << " failed simulations):\n\n| metric [mrad] | joint 1 P50 | joint 1 P95 (95 % CI) | joint 2 P50 | joint 2 P95 (95 % CI) |\n"
     << "|---|---|---|---|---|\n";
  for (const char* metric : {"rms_error", "max_abs_error", "final_error"}) {
    md << "| " << metric << " |";
    for (int j = 1; j <= 2; ++j) {
      const nlohmann::json& s = m.at(std::string(metric) + std::to_string(j));
      const auto val = [&](const char* k) { return s.at(k).is_null() ? std::nan("") : s.at(k).get<double>(); };
      const nlohmann::json& ci = s.at("p95_ci95");
      md << " " << fmt(1e3 * val("p50")) << " | " << fmt(1e3 * val("p95")) << " ("
         << (ci[0].is_null() ? std::string("n/a") : fmt(1e3 * ci[0].get<double>())) << ", "
         << (ci[1].is_null() ? std::string("n/a") : fmt(1e3 * ci[1].get<double>())) << ") |";
    }
    md << "\n";
  }
  md << "\n";
  for (const nlohmann::json& spec : robustness.at("specs")) {
    md << "- P(" << spec.at("metric").get<std::string>() << " > " << fmt(1e3 * spec.at("limit").get<double>())
       << " mrad) = " << fmt(100.0 * spec.at("probability").get<double>(), "%.3g") << " % (Wilson 95 % ["
       << fmt(100.0 * spec.at("wilson_ci95")[0].get<double>(), "%.3g") << ", "
       << fmt(100.0 * spec.at("wilson_ci95")[1].get<double>(), "%.3g") << "] %)\n";
  }
  if (run.truth_before && run.truth_after) {
    const sim::Metrics &b = run.truth_before->metrics, &a = run.truth_after->metrics;
    md << "\nThe true gripper of this simulated study (unknown to the controller; payload "
       << fmt(1e3 * run.truth->payload_mass) << " g) tracks the move with RMS error "
       << fmt(1e3 * a.rms_error[0]) << " / " << fmt(1e3 * a.rms_error[1]) << " mrad and final error "
       << fmt(1e3 * a.final_error[0]) << " / " << fmt(1e3 * a.final_error[1]) << " mrad (joints 1 / 2) with the chosen "
       << "gains and the identified model, against " << fmt(1e3 * b.rms_error[0]) << " / " << fmt(1e3 * b.rms_error[1])
       << " and " << fmt(1e3 * b.final_error[0]) << " / " << fmt(1e3 * b.final_error[1])
       << " mrad with the study's gains and the model it started from; peak torques " << fmt(1e3 * a.peak_abs_torque[0])
       << " / " << fmt(1e3 * a.peak_abs_torque[1]) << " mN m.\n";
  }
  for (const PlotSet::Figure& f : plots.figures) md << "\n![" << f.title << "](" << f.stem << ".png)\n";

  md << "\n## Stages\n\nEach stage wrote its own folder with its report, data and `resolved.ini`; `stages/*.ini` "
     << "repeat one stage alone.\n\n"
     << "1. [identify](identify/report.md): the designed excitation, the fit, intervals and correlations.\n"
     << "2. [tune-nominal](tune-nominal/report.md): " << run.nominal.algorithm << ", " << run.nominal.evaluations
     << " evaluations, " << fmt(run.nominal.time_s, "%.3g") << " s, stopped: " << run.nominal.stopping_reason
     << "; active: " << (run.nominal.active.empty() ? std::string("none") : run.nominal.active.front()) << ".\n"
     << "3. [tune-robust](tune-robust/report.md): " << run.robust.evaluations << " evaluations in "
     << run.robust.backoff_rounds << " back-off round(s), " << fmt(run.robust.time_s, "%.3g") << " s.\n"
     << "4. [robustness](robustness/report.md): statistics, histograms, envelopes and sweeps.\n\n"
     << "Whole pipeline: " << fmt(run.time_s, "%.3g") << " s. flgrip " << version() << ".\n";
  return md.str();
}

}  // namespace flgrip::report
